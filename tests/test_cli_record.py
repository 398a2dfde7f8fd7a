"""`pafart record` / `pafart info` end to end, and the scenario errors of the spec."""

from __future__ import annotations

import ctypes
import os
import subprocess
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import PAFART, PAPER, SCENARIOS, error_lines
from conftest import TINY_SCENARIO as BASE

from cli.main import cli

BROKEN = [
    ("format = 2" + BASE[10:], "format: unsupported format 2"),
    (BASE.replace('name = "t"\n', ""), "name: is required"),
    (BASE + "colour = 3\n", "trials[0].colour: unknown key"),
    (BASE.replace('[world]', 'flavour = 1\n[world]'), "flavour: unknown key"),
    (BASE.replace("[0.0, 0.0, 4.0, 4.0]", "[0.0, 0.0, 4.0]"), "world.bounds: must be a list of 4"),
    (BASE.replace("[1.0, 1.0, 2.0, 2.0]", "[2.0, 1.0, 1.0, 2.0]"),
     "world.obstacles[0].rect: needs x0 < x1"),
    (BASE.replace("[1.0, 1.0, 2.0, 2.0]", "[3.5, 1.0, 4.5, 2.0]"),
     "world.obstacles[0].rect: [3.5, 1.0, 4.5, 2.0] lies outside world.bounds"),
    (BASE.replace("[0.5, 0.5, 0.0]", "[1.5, 1.5, 0.0]"), "trials[0].start: robot at (1.5, 1.5) "
     "overlaps obstacle 'a'"),
    (BASE.replace("[0.5, 0.5, 0.0]", "[0.1, 0.5, 0.0]"), "trials[0].start: robot (radius 0.25 m)"),
    (BASE.replace('id = "a"', "id = 3"), "world.obstacles[0].id: must be a string, got 3"),
    (BASE.replace("waypoints = [[3.0, 0.5]]\n", ""), "trials[0].goal: is required for a trial "
     "without waypoints"),
    (BASE + '[[trials.changes]]\nat = 1.0\nremove = ["zzz"]\n',
     "trials[0].changes[0].remove[0]: no obstacle 'zzz' is present then"),
    (BASE + '[[trials.changes]]\nat = -1.0\n', "trials[0].changes[0].at: must be >= 0.0"),
    (BASE + '[robot]\nradius = "big"\n', "robot.radius: must be a number"),
    (BASE.replace("rect = [1.0, 1.0, 2.0, 2.0]",
                  'rect = [1.0, 1.0, 2.0, 2.0]\n[[world.obstacles]]\nid = "a"\n'
                  "rect = [3, 3, 3.5, 3.5]"),
     "world.obstacles[1].id: duplicate obstacle id 'a'"),
    ("format = 1\nname = [", "is not valid TOML"),
    (BASE + "[sensors.laser]\nbeams = 2.5\n", "sensors.laser.beams: must be an integer"),
]


@pytest.mark.parametrize(("text", "message"), BROKEN)
def test_broken_scenarios_get_one_line_and_exit_2(tmp_path: Path, text: str, message: str):
    scenario = tmp_path / "broken.toml"
    scenario.write_text(text)
    out = tmp_path / "out.mcap"
    result = CliRunner().invoke(cli, ["record", str(scenario), "-o", str(out)])
    assert result.exit_code == 2, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines[-1].startswith("pafart: error: ")
    assert f"{scenario}: {message}" in lines[-1] if not message.startswith("is not") else \
        message in lines[-1]
    assert "Traceback" not in result.output
    assert not out.exists()


def test_goal_mode_records(tmp_path: Path) -> None:
    scenario = tmp_path / "goal.toml"
    scenario.write_text(BASE.replace("waypoints = [[3.0, 0.5]]", "goal = [3, 3, 3.5, 3.5]")
                        + "[navigation]\nmin_cell_size = 0.2\n")
    out = tmp_path / "o.mcap"
    result = CliRunner().invoke(cli, ["record", str(scenario), "-o", str(out)])
    assert result.exit_code == 0, result.output
    info = CliRunner().invoke(cli, ["info", str(out)])
    assert "ok" in info.stdout  # the trial reached its goal


def test_navigation_model_and_parameters_from_the_command_line(tmp_path: Path) -> None:
    from pafart_tools.logio import open_log

    scenario = tmp_path / "goal.toml"
    scenario.write_text(BASE.replace("waypoints = [[3.0, 0.5]]", "goal = [3, 3, 3.5, 3.5]"))
    out = tmp_path / "o.mcap"
    result = CliRunner().invoke(cli, ["record", str(scenario), "-o", str(out), "--model",
                                      "fartna", "--set", "sbg=0.8", "--set", "initial_splits=2"])
    assert result.exit_code == 0, result.output
    with open_log(out) as log:
        navigation = log.metadata["navigation"]
    assert (navigation["model"], navigation["sbg"], navigation["initial_splits"]) == \
        ("fartna", 0.8, 2)
    for bad, message in (("bogus=1", "unknown parameter; valid: model, sbg"),
                         ("sbg=-1", "sbg = -1.0 is out of range"),
                         ("max_aims=many", "not a valid int")):
        gone = tmp_path / "bad.mcap"
        result = CliRunner().invoke(cli, ["record", str(scenario), "-o", str(gone), "--set", bad])
        assert result.exit_code == 2 and message in result.stderr and not gone.exists()
        assert len(result.stderr.strip().splitlines()) == 1


def test_navigation_table_is_validated(tmp_path: Path) -> None:
    scenario = tmp_path / "nav.toml"
    scenario.write_text(BASE + "[navigation]\nmodel = \"octree\"\n")
    result = CliRunner().invoke(cli, ["record", str(scenario), "-o", str(tmp_path / "o.mcap")])
    assert result.exit_code == 2 and "navigation.model: must be one of pafartna, fartna, grid" in \
        result.stderr


def _as_an_ordinary_user() -> None:
    """In the child, before exec: root without CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH obeys
    file permissions like any user (CI runs as root)."""
    libc = ctypes.CDLL(None, use_errno=True)
    for capability in (1, 2):
        if libc.prctl(24, capability, 0, 0, 0) != 0:  # PR_CAPBSET_DROP
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def test_unwritable_output_leaves_no_file(tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    result = subprocess.run([*PAFART, "record", "smoke", "-o", str(locked / "x.mcap")],
                            capture_output=True, text=True, timeout=600, check=False,
                            preexec_fn=_as_an_ordinary_user if os.geteuid() == 0 else None)
    assert result.returncode == 2, result.stderr
    assert error_lines(result.stderr) == [f"pafart: error: {locked / 'x.mcap'}: cannot write "
                                          "here: Permission denied"]
    assert list(locked.iterdir()) == []


def test_output_in_missing_directory_leaves_nothing(tmp_path: Path) -> None:
    result = CliRunner().invoke(cli, ["record", "smoke", "-o", str(tmp_path / "no" / "x.mcap")])
    assert result.exit_code == 2
    assert "cannot write" in result.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", [*PAPER, "smoke"])
def test_record_then_info(tmp_path: Path, name: str) -> None:
    out = tmp_path / f"{name}.mcap"
    runner = CliRunner()
    result = runner.invoke(cli, ["record", str(SCENARIOS[name]), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert "world change(s)" in result.stdout and "0 stuck event(s)" in result.stdout
    info = runner.invoke(cli, ["info", str(out)])
    assert info.exit_code == 0, info.output
    for needle in ("log format 1", "/scan", "sensor_msgs/msg/LaserScan", "10.00 Hz",
                   f"scenario_name: {name}", "world changes:" if name != "smoke" else "trials:"):
        assert needle in info.stdout


def test_info_refuses_a_non_log(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_text("hello")
    result = CliRunner().invoke(cli, ["info", str(bad)])
    assert result.exit_code == 2
    assert result.stderr.strip().count("\n") == 0 and "bad.mcap" in result.stderr


def test_every_command_has_help() -> None:
    runner = CliRunner()
    for command in ["--help", "record --help", "info --help"]:
        result = runner.invoke(cli, command.split())
        assert result.exit_code == 0 and "Usage" in result.output


def test_paper_scenarios_follow_section_vii() -> None:
    from pafart_tools.sim import load_scenario

    for name in PAPER:
        sc = load_scenario(SCENARIOS[name])
        assert sc.bounds == (0.0, 0.0, 7.2, 7.0)
        assert sc.laser.max_range == 2.0 and round(sc.laser.aperture * 180 / 3.141592653589793) \
            == 30
        assert sc.ir.count == 16
        assert any(c.remove for t in sc.trials for c in t.changes)  # a Class 2 change
    assert len(load_scenario(SCENARIOS["exp3-five-trials"]).trials) == 5
