"""The ground-truth-free metrics score how well the map built so far predicts the next scan
(issue 12), and the summary keeps each time-series metric's final value and whole-log mean."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pafart_tools.bundle import read_bundle
from pafart_tools.logio import open_log
from pafart_tools.logio.carmen import import_carmen
from pafart_tools.metrics import beam_metrics
from pafart_tools.models import create_model
from pafart_tools.perception import PerceptionParams, sensor_pose
from pafart_tools.replay import METRIC_COLUMNS, PREDICTION_METRICS, replay
from pafart_tools.report.plots import timeseries_panels
from pafart_tools.types import Pose2D

INTEL = (Path(__file__).resolve().parents[1] / "datasets" / "real" / "intel-lab-gfs-corrected"
         / "intel-corrected.log.gz")

DEFAULT_RANGE = PerceptionParams.perceptual_range  # what replay judges a model without one by


@pytest.mark.parametrize("model", ["pafartna", "grid"])
def test_each_row_predicts_the_next_scan_before_learning_it(smoke_log: Path, tmp_path: Path,
                                                            model: str) -> None:
    run = replay(smoke_log, tmp_path / "b", model=model, every=3.0)
    with open_log(smoke_log) as log:
        steps = [s for s in log.steps() if s.laser is not None]
        meta = log.metadata
    mount = Pose2D(*meta["laser"]["mount"])
    learner = create_model(model, meta["world_bounds"], {}, mount)
    learned = 0
    checked = 0
    for row in run.timeseries:
        while learned < row["scans"]:  # the map as it was at this evaluation
            learner.update(steps[learned], steps[learned].odom)
            learned += 1
        if learned == len(steps):
            assert all(math.isnan(row[k]) for k in PREDICTION_METRICS)  # nothing left to predict
            continue
        nxt = steps[learned]
        expected = beam_metrics(learner.rects(), nxt.laser, sensor_pose(nxt.odom, mount), 0.05,
                                getattr(learner, "perceptual_range", DEFAULT_RANGE))
        assert {k: row[k] for k in PREDICTION_METRICS} == pytest.approx(expected, nan_ok=True)
        checked += 1
    assert checked >= 10


def test_summary_holds_final_values_and_whole_log_means(smoke_log: Path, tmp_path: Path) -> None:
    run = replay(smoke_log, tmp_path / "b", every=2.0)
    summary = read_bundle(run.path).summary
    for k in METRIC_COLUMNS:
        values = np.array([row[k] for row in run.timeseries], dtype=float)
        defined = values[~np.isnan(values)]
        assert summary[f"{k}_mean"] == pytest.approx(defined.mean())
        assert summary[k] == pytest.approx(defined[-1])
    assert 0.0 <= summary["free_intrusion_mean"] <= 1.0
    assert summary["hit_coverage_mean"] < 1.0  # the next scan is not the one just learned


def test_a_log_without_ground_truth_draws_only_what_it_has(tmp_path: Path) -> None:
    log = tmp_path / "intel.mcap"
    import_carmen(INTEL, log)
    bundle = read_bundle(replay(log, tmp_path / "b", every=20.0).path)
    drawn = [keys for keys, _ in timeseries_panels([bundle])]
    assert ("false_occupied_area",) not in drawn and ("phantom_fars",) not in drawn
    assert ("free_intrusion",) in drawn and ("beam_contradiction", "hit_coverage") in drawn
