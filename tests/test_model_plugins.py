"""Bring your own map model: a plugin from another installed distribution replays, records in
goal mode and reports like a built-in one; a model that maps nothing replays cleanly."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import PAFART, TINY_SCENARIO, error_lines

from pafart_tools import ConfigError
from pafart_tools.bundle import read_bundle
from pafart_tools.models import available_models, create_model, model_spec, register_model
from pafart_tools.replay import replay

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "examples" / "decaying-grid-plugin"
GOAL = TINY_SCENARIO.replace("waypoints = [[3.0, 0.5]]", "goal = [3, 3, 3.5, 3.5]")


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example plugin installed by pip as its own distribution, in a directory of its own;
    beside it a broken distribution whose entry point names a module that does not exist."""
    target = tmp_path_factory.mktemp("site")
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                    str(target), str(PLUGIN)], check=True, capture_output=True)
    broken = target / "broken_model-1.0.dist-info"
    broken.mkdir()
    (broken / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-model\nVersion: 1.0\n")
    (broken / "entry_points.txt").write_text("[pafart.models]\nbroken = no_such_module:factory\n")
    return target


def _pafart(site: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT)])}
    return subprocess.run([*PAFART, *args], capture_output=True, text=True, env=env, cwd=cwd,
                          timeout=600, check=False)


def test_an_installed_plugin_replays_records_and_reports(site: Path, smoke_log: Path,
                                                        tmp_path: Path) -> None:
    listed = _pafart(site, "models", "-v", cwd=tmp_path)
    assert listed.returncode == 0, listed.stderr
    line = next(ln for ln in listed.stdout.splitlines() if ln.startswith("decaying-grid"))
    assert "pafart-decaying-grid" in line and "resolution=0.1, decay=0.98" in listed.stdout

    run = _pafart(site, "replay", str(smoke_log), "-o", "b", "--model", "decaying-grid",
                  "--set", "decay=0.9", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    bundle = read_bundle(tmp_path / "b")
    assert bundle.info["model"] == "decaying-grid" and bundle.info["params"]["decay"] == 0.9
    assert bundle.summary["n_categories"] > 0 and bundle.summary["points"] > 0

    (tmp_path / "goal.toml").write_text(GOAL)
    record = _pafart(site, "record", "goal.toml", "-o", "goal.mcap", "--model", "decaying-grid",
                     cwd=tmp_path)
    assert record.returncode == 0, record.stderr
    info = json.loads(_pafart(site, "info", "goal.mcap", "--json", cwd=tmp_path).stdout)
    assert info["metadata"]["navigation"]["model"] == "decaying-grid"
    assert info["trials"] and "success" in info["trials"][0]

    report = _pafart(site, "report", "b", "-o", "r.html", cwd=tmp_path)
    assert report.returncode == 0, report.stderr
    assert "decaying-grid" in (tmp_path / "r.html").read_text()


def test_a_plugin_refuses_names_it_does_not_declare(site: Path, smoke_log: Path,
                                                   tmp_path: Path) -> None:
    run = _pafart(site, "replay", str(smoke_log), "-o", "b", "--model", "decaying-grid",
                  "--set", "max_far_size=0.4", cwd=tmp_path)
    assert run.returncode == 2
    assert error_lines(run.stderr) == ["pafart: error: --set max_far_size: not a parameter of "
                                       "model decaying-grid; its parameters: resolution, decay, "
                                       "threshold"]
    bad = _pafart(site, "replay", str(smoke_log), "-o", "b", "--model", "decaying-grid",
                  "--set", "decay=7", cwd=tmp_path)
    assert bad.returncode == 2 and "model decaying-grid refused its settings: decay = 7.0" in \
        bad.stderr
    assert not (tmp_path / "b").exists()


def test_a_broken_plugin_is_one_error_line_and_harms_no_other(site: Path, smoke_log: Path,
                                                             tmp_path: Path) -> None:
    run = _pafart(site, "replay", str(smoke_log), "-o", "b", "--model", "broken", cwd=tmp_path)
    assert run.returncode == 2
    [line] = error_lines(run.stderr)
    assert "model 'broken' (no_such_module:factory, from broken-model) cannot be loaded" in line
    assert _pafart(site, "replay", str(smoke_log), "-o", "ok", cwd=tmp_path).returncode == 0


class _Nothing:
    """A model that never marks anything occupied."""

    n_categories = 0
    model_bytes = 0

    def update(self, step, pose):
        return []

    def rects(self):
        return np.empty((0, 4))


def test_a_model_that_maps_nothing_replays_cleanly(smoke_log: Path, tmp_path: Path) -> None:
    register_model("nothing", lambda bounds, settings, mount: _Nothing())
    assert "nothing" in available_models()
    result = replay(smoke_log, tmp_path / "b", model="nothing")
    s = result.summary
    assert (s["n_categories"], s["false_occupied_area"], s["phantom_fars"]) == (0, 0.0, 0)
    assert s["points"] > 0  # counted by replay: the model does not count its own
    assert s["hit_coverage"] == 0.0 and s["beam_contradiction"] == 0.0


def test_the_builtin_models_come_from_entry_points() -> None:
    for name in ("pafartna", "fartna", "grid"):
        spec = model_spec(name)
        assert spec.origin == "pafart-tools" and spec.target.startswith("pafart_tools.")
    with pytest.raises(ConfigError, match="unknown model 'octree'; choose one of pafartna, "
                                          "fartna, grid"):
        create_model("octree", (0, 0, 1, 1))


def test_docs_list_every_builtin_parameter_with_its_default() -> None:
    from pafart_tools.models import parameters_markdown

    docs = (ROOT / "docs" / "parameters.md").read_text()
    assert parameters_markdown() in docs, (
        "docs/parameters.md is stale: paste python -c 'from pafart_tools.models import "
        "parameters_markdown; print(parameters_markdown())'")


@pytest.mark.parametrize("rects", [np.full((1, 4), np.nan), np.zeros((2, 3)),
                                   np.array([[1.0, 0.0, 0.0, 1.0]])])
def test_a_model_whose_map_is_not_boxes_is_one_error(smoke_log: Path, tmp_path: Path,
                                                     rects: np.ndarray) -> None:
    class Broken(_Nothing):
        def rects(self):
            return rects

    register_model("broken-boxes", lambda bounds, settings, mount: Broken())
    with pytest.raises(ConfigError, match=r"model broken-boxes: rects\(\) must be finite"):
        replay(smoke_log, tmp_path / "b", model="broken-boxes")
    assert not (tmp_path / "b").exists()
