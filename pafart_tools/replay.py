"""`replay`: a log through a map model, with metrics against ground truth, into a bundle.

    from pafart_tools.replay import replay
    result = replay("exp2.mcap", "exp2-pafartna", model="pafartna", settings={"max_far_size": 0.4})
    result.summary["false_occupied_area"]

The log is streamed (bounded memory for any length). Metrics are evaluated every ``every``
seconds of log time, at each world change (after it) and at each trial end.
"""

from __future__ import annotations

import math
import resource
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import __version__
from .bundle import BUNDLE_FORMAT, BundleBuilder, log_reference
from .errors import ConfigError, LogError
from .logio import open_log
from .logio.contract import Frames
from .mapfile import MapWriter
from .metric_table import (
    EVALUATION_METRICS,
    GROUND_TRUTH_METRICS,
    PREDICTION_METRICS,
    RUN_METRICS,
)
from .metrics import GroundTruth, LabelsExhausted, beam_metrics, map_metrics
from .models import MapModel, create_model, model_parameters
from .occupancy import FreeSpace, GridGeometry, default_geometry, grid_geometry
from .perception import PerceptionParams, sensor_pose
from .planning.evaluate import evaluate_plan
from .planning.optimal import shortest_path_length
from .types import Event, Pose2D, Step, WorldUpdate

if TYPE_CHECKING:
    from .live.serve import LiveView

__all__ = ["TIMESERIES_COLUMNS", "TRIAL_COLUMNS", "ReplayResult", "replay"]

METRIC_COLUMNS = EVALUATION_METRICS  # every evaluation row's metrics (metric_table)
TIMESERIES_COLUMNS = ["t", "trial", "event", *METRIC_COLUMNS, "scans", "points"]
NAVIGATION_COLUMNS = ["real_aims", "predictive_aims", "splits", "merges"]
TRIAL_COLUMNS = ["trial", "t_start", "t_end", "elapsed_time", "path_length", "optimal_length",
                 "ratio", "stuck_count", "success", "reason", *NAVIGATION_COLUMNS,
                 "plan_length", "plan_success", "plan_collision_free", *METRIC_COLUMNS]


@dataclass
class ReplayResult:
    path: Path
    summary: dict[str, float]
    timeseries: list[dict[str, Any]]
    trials: list[dict[str, Any]]
    info: dict[str, Any]


def _git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).parent, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def replay(
    log_path: str | Path,
    output: str | Path,
    model: str = "pafartna",
    settings: Mapping[str, Any] | None = None,
    pose: str = "odom",
    every: float = 1.0,
    gap: float | None = None,
    tol: float = 0.05,
    progress: Callable[[float], None] | None = None,
    plan_eval: bool = False,
    occupancy_resolution: float | None = None,
    live: LiveView | None = None,
) -> ReplayResult:
    """Replay ``log_path`` with ``model`` and write the results bundle ``output``.

    ``model``: any name of ``pafart_tools.models.available_models()``; ``settings``: its
    parameters (name -> value or text), as ``--set`` gives them.
    ``pose``: "odom" (what the robot believed) or "truth" (the simulator's true pose).
    ``gap``: the security border gap of ``false_occupied_area`` (default: the robot radius).
    ``progress(fraction)`` is called as log time advances. ``plan_eval``: at each trial start,
    plan from the start to the goal on the learned map (parti-game in predictive mode) and
    report that plan's length and whether it is collision-free in the true world.
    ``occupancy_resolution``: the cell size (m) of map.mcap's OccupancyGrid on ``/map``; 0
    writes none; default 0.05 m, coarsened by doubling for a world too large for it (none for
    a world too large even for 100 m cells).
    ``live``: a ``pafart_tools.live.serve.LiveView`` that shows the replay in Foxglove as it
    runs, paced at its rate; the bundle is the same without.
    """
    if pose not in ("odom", "truth"):
        raise ConfigError(f"--pose must be odom or truth, got {pose!r}")
    if not 0.001 <= every <= 1e6:  # NaN too
        raise ConfigError(f"--every must lie in [0.001, 1e6] seconds of log time, got {every}")
    if gap is not None and not 0 <= gap <= 100:
        raise ConfigError(f"gap must lie in [0, 100] m, got {gap}")
    log_path = Path(log_path)
    with open_log(log_path) as log:
        meta = log.metadata
        bounds = meta.get("world_bounds")
        if not (isinstance(bounds, list) and len(bounds) == 4):
            raise LogError(f"{log_path}: the log's metadata has no world_bounds")
        counts = {t.topic: t.count for t in log.topics()}
        if counts and not counts.get("/scan"):
            raise LogError(f"{log_path}: no laser scans (/scan has no messages)")
        laser_cfg = meta.get("laser") or {}
        mount = Pose2D(*laser_cfg.get("mount", (0.0, 0.0, 0.0)))
        learner = create_model(model, bounds, settings, mount)
        geometry = _occupancy_geometry(bounds, occupancy_resolution)
        gap = float(meta.get("robot_radius", 0.25)) if gap is None else float(gap)
        try:
            truth = GroundTruth(tuple(bounds), tol)
        except ValueError as exc:
            raise LogError(f"{log_path}: metadata world_bounds: {exc}") from None
        start_ns, end_ns = log.time_range_ns()
        builder = BundleBuilder(output)
        recorder = None
        try:
            recorder = MapWriter(builder.file("map.mcap"))
            run = _Run(model, learner, truth, gap, pose, every,
                       recorder, log_path, mount, plan_eval,
                       None if geometry is None else FreeSpace(geometry), live)
            if live is not None:
                names = meta.get("frames") or {}
                live.begin(Frames()._replace(**{k: v for k, v in names.items()
                                                if k in Frames._fields}), mount)
            wall = time.perf_counter()
            span = max(end_ns - start_ns, 1)
            for record in log.records():
                run.feed(record)
                if progress is not None and isinstance(record, Step) and run.scans % 50 == 0:
                    progress(min(1.0, (record.stamp_ns - start_ns) / span))
            run.finish()
            wall = time.perf_counter() - wall
            if run.scans == 0:
                raise LogError(f"{log_path}: no laser scans to replay")
            info = {
                "tool": "pafart-tools", "tool_version": __version__, "git_commit": _git_commit(),
                "bundle_format": BUNDLE_FORMAT,
                **log_reference(log_path, output),
                "scenario_name": meta.get("scenario_name"), "source": meta.get("source"),
                "model": model, "pose": pose, "every": every, "gap": gap, "tol": tol,
                "plan_eval": plan_eval,
                "occupancy_resolution": None if geometry is None else geometry.resolution,
                "vigilance": getattr(learner, "vigilance", None),
                "params": model_parameters(learner, settings), "world_bounds": bounds,
                "python": sys.version.split()[0],
            }
            summary = run.summary(wall, (end_ns - start_ns) / 1e9)
            recorder.metrics(run.rows)
            recorder.close()
            builder.write_json("info.json", info)
            builder.write_json("summary.json", summary)
            builder.write_csv("timeseries.csv", run.rows, TIMESERIES_COLUMNS)
            builder.write_csv("trials.csv", run.trial_rows(), TRIAL_COLUMNS)
            path = builder.commit()
        except BaseException:
            if recorder is not None:
                recorder.abort()
            builder.abort()
            raise
    if progress is not None:
        progress(1.0)
    return ReplayResult(path, summary, run.rows, run.trial_rows(), info)


def _occupancy_geometry(bounds, resolution: float | None) -> GridGeometry | None:
    if resolution == 0:
        return None
    return default_geometry(bounds) if resolution is None else grid_geometry(bounds, resolution)


class _Run:
    """The replay loop's state: learner, truth, evaluation cadence, trials."""

    def __init__(self, model_name: str, learner: MapModel, truth: GroundTruth, gap: float,
                 pose: str, every: float, recorder: MapWriter, log_path: Path, laser_mount: Pose2D,
                 plan_eval: bool = False, free_space: FreeSpace | None = None,
                 live: LiveView | None = None) -> None:
        self.model_name = model_name
        self.learner, self.truth, self.gap, self.pose = learner, truth, gap, pose
        self.laser_mount = laser_mount
        self.perceptual_range = getattr(learner, "perceptual_range",
                                        PerceptionParams.perceptual_range)
        self.count_returns = not hasattr(learner, "points_learned")
        self.returns = 0  # laser and IR returns fed, for a model that does not count points
        self.every_ns = round(every * 1e9)
        self.recorder = recorder
        self.log_path = log_path
        self.rows: list[dict[str, Any]] = []
        self.trials: dict[int, dict[str, Any]] = {}
        self.trial = -1
        self.next_eval: int | None = None
        self.scans = 0
        self.map_seconds = 0.0
        self.events: dict[str, int] = {}
        self.trial_evaluations: dict[int, dict[str, Any]] = {}  # trial -> its end's row
        self.has_truth = False
        self.stamp = 0
        self.plan_eval = plan_eval
        self._trial_task: tuple | None = None
        self._unpredicted: list[dict[str, Any]] = []  # rows waiting for the next scan
        self._evaluated: np.ndarray | None = None  # and the map they were made with
        self.free_space = free_space
        self.live = live

    def feed(self, record: Step | WorldUpdate | Event) -> None:
        if isinstance(record, WorldUpdate):
            self.has_truth = True
            try:
                self.truth.apply(record)
            except LabelsExhausted as exc:
                raise LogError(f"{self.log_path}: world update at t = "
                               f"{record.stamp_ns / 1e9:.3f} s: {exc}") from None
            if self.scans:
                self.evaluate(record.stamp_ns, "world_change")
        elif isinstance(record, Event):
            if record.kind == "trial_start":
                self.trial = int(record.data.get("trial", self.trial + 1))
                self.trials[self.trial] = {"trial": self.trial, "t_start": record.stamp_ns / 1e9}
                self._trial_task = (record.data.get("start"), record.data.get("goal"))
            elif record.kind == "trial_end":
                row_of_trial = self.trials.setdefault(self.trial, {"trial": self.trial})
                row_of_trial.update({k: record.data.get(k) for k in (
                    "t_end", "path_length", "stuck_count", "success", "reason",
                    *NAVIGATION_COLUMNS)})
                if row_of_trial.get("t_end") is not None:
                    row_of_trial["elapsed_time"] = row_of_trial["t_end"] - row_of_trial["t_start"]
                optimal = row_of_trial.get("optimal_length")
                if optimal and row_of_trial.get("path_length") is not None:
                    row_of_trial["ratio"] = row_of_trial["path_length"] / optimal
                self.trial_evaluations[self.trial] = self.evaluate(record.stamp_ns, "trial_end")
        elif isinstance(record, Step):
            self.step(record)

    def _start_trial(self) -> None:
        """At the trial's first scan (after its at = 0 changes): the reference path in the
        true world and, with ``plan_eval``, the plan the learned map gives."""
        start, goal = self._trial_task
        self._trial_task = None
        if start is None or goal is None:
            return
        row = self.trials[self.trial]
        centre = ((goal[0] + goal[2]) / 2, (goal[1] + goal[3]) / 2)
        if self.has_truth:
            row["optimal_length"] = shortest_path_length(start, centre, self.truth.boxes(),
                                                         self.truth.bounds, self.gap)
        if self.plan_eval:
            row.update(evaluate_plan(self._rects(), start, goal, self.truth.bounds,
                                     self.gap, self.truth.boxes() if self.has_truth else None))

    def step(self, step: Step) -> None:
        if step.laser is None:
            return
        if self._trial_task is not None:
            self._start_trial()
        if np.isnan(step.laser.ranges_m).any() or (step.ir is not None
                                                    and np.isnan(step.ir.ranges_m).any()):
            raise LogError(f"{self.log_path}: scan at t = {step.stamp_ns / 1e9:.3f} s has NaN "
                           "ranges")
        robot = step.odom if self.pose == "odom" else step.truth
        if robot is None:
            other = "truth" if self.pose == "odom" else "odom"
            raise LogError(f"{self.log_path}: the log has no {self.pose} pose at t = "
                           f"{step.stamp_ns / 1e9:.3f} s; try --pose {other}")
        if self._unpredicted:
            self._predict(step, robot)
        if self.count_returns:
            self.returns += _returns(step.laser) + (0 if step.ir is None else _returns(step.ir))
        start = time.perf_counter()
        for event in self.learner.update(step, robot):
            self.events[event.kind] = self.events.get(event.kind, 0) + 1
        self.map_seconds += time.perf_counter() - start
        self.scans += 1
        self.stamp = step.stamp_ns
        if self.free_space is not None:
            self.free_space.observe(step.laser, sensor_pose(robot, self.laser_mount))
        if step.truth is not None:
            self.truth.observe(step.laser, sensor_pose(step.truth, self.laser_mount))
        if self.live is not None:
            self.live.scan(step, robot)
        if self.next_eval is None:
            self.next_eval = step.stamp_ns + self.every_ns
        elif step.stamp_ns >= self.next_eval:
            self.evaluate(step.stamp_ns, "cadence")
            while self.next_eval <= step.stamp_ns:
                self.next_eval += self.every_ns

    def _rects(self) -> np.ndarray:
        """The model's boxes, checked: a plugin's map is outside input like any other."""
        rects = np.asarray(self.learner.rects(), dtype=np.float64)
        if rects.ndim != 2 or rects.shape[1] != 4 or not np.isfinite(rects).all() or \
                (rects[:, 2:] < rects[:, :2]).any():
            raise ConfigError(f"model {self.model_name}: rects() must be finite (N, 4) boxes "
                              f"x0 <= x1, y0 <= y1; got shape {rects.shape}")
        return rects

    def evaluate(self, stamp_ns: int, event: str) -> dict[str, Any]:
        rects = self._rects()
        row: dict[str, Any] = {"t": stamp_ns / 1e9, "trial": self.trial, "event": event,
                               "n_categories": self.learner.n_categories,
                               "scans": self.scans, "points": self._points()}
        if self.has_truth:
            row.update(map_metrics(rects, self.truth, self.gap))
        else:
            row.update(dict.fromkeys(GROUND_TRUTH_METRICS, float("nan")))
        row.update(dict.fromkeys(PREDICTION_METRICS, float("nan")))
        self._unpredicted.append(row)
        self._evaluated = rects
        occupancy = None if self.free_space is None else (self.free_space.geometry,
                                                          self.free_space.grid(rects))
        self.recorder.snapshot(stamp_ns, rects, occupancy)
        if self.live is not None:
            self.live.snapshot(stamp_ns, rects, occupancy, row)
        self.rows.append(row)
        return row

    def _points(self) -> int:
        learned = getattr(self.learner, "points_learned", None)
        return self.returns if learned is None else int(learned)

    def _predict(self, step: Step, robot: Pose2D) -> None:
        """The ground-truth-free metrics of the rows waiting: how well the map as it was at
        their evaluation (nothing has been learned since) predicts this scan, before the map
        learns it, in the map's own frame."""
        metrics = beam_metrics(self._evaluated, step.laser,
                               sensor_pose(robot, self.laser_mount), self.truth.tol,
                               self.perceptual_range)
        for row in self._unpredicted:
            row.update(metrics)
        self._unpredicted = []

    def finish(self) -> None:
        """A last evaluation at the last scan, unless one was made there already. The rows
        after the last scan have no scan to predict: their prediction metrics stay NaN."""
        if self.scans and (not self.rows or self.rows[-1]["t"] * 1e9 < self.stamp):
            self.evaluate(self.stamp, "end")

    def trial_rows(self) -> list[dict[str, Any]]:
        """One row per trial, with the metrics of the evaluation at its end."""
        rows = []
        for k in sorted(self.trials):
            row = dict(self.trials[k])
            evaluation = self.trial_evaluations.get(k)
            if evaluation is not None:
                row.update({c: evaluation[c] for c in METRIC_COLUMNS})
            rows.append(row)
        return rows

    def summary(self, wall_seconds: float, log_seconds: float) -> dict[str, float]:
        learner = self.learner
        x0, y0, x1, y1 = self.truth.bounds
        grid_bytes = math.ceil((x1 - x0) / 0.05) * math.ceil((y1 - y0) / 0.05) * 4
        points = max(self._points(), 1)
        summary: dict[str, float] = {}
        for k in METRIC_COLUMNS:  # the final value (the last one defined) and the log's mean
            values = np.array([row[k] for row in self.rows], dtype=np.float64)
            defined = values[~np.isnan(values)]
            summary[k] = float(defined[-1]) if len(defined) else float("nan")
            summary[f"{k}_mean"] = float(defined.mean()) if len(defined) else float("nan")
        run = {
            "scans": self.scans,
            "points": self._points(),
            "points_dropped": getattr(learner, "points_dropped", 0),
            "model_bytes": learner.model_bytes,
            "grid_bytes_same_area": grid_bytes,
            "created": self.events.get("created", 0),
            "pruned": self.events.get("pruned", 0),
            "shrunk": self.events.get("shrunk", 0),
            "split": self.events.get("split", 0),
            "us_per_point": self.map_seconds / points * 1e6,
            "us_per_scan": self.map_seconds / max(self.scans, 1) * 1e6,
            "replay_seconds": wall_seconds,
            "realtime_factor": log_seconds / wall_seconds if wall_seconds > 0 else float("nan"),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        }
        assert list(run) == RUN_METRICS, "a run metric is missing from metric_table or here"
        summary.update(run)
        return summary


def _returns(scan) -> int:
    r = scan.ranges_m
    return int((np.isfinite(r) & (scan.range_min <= r) & (r <= scan.range_max)).sum())
