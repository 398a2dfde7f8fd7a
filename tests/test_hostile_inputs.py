"""Hostile inputs (issue 13): malformed log metadata and events, scenarios, options and special
files as inputs all end with one line naming the file and what is wrong, exit status 2."""

from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import PAFART, error_lines, one_error_line

from cli.main import cli
from pafart_tools.logio import LogWriter, open_log
from pafart_tools.types import Event, Pose2D


def _rewrite(smoke: Path, out: Path, metadata: dict | None = None,
             extra: Event | None = None) -> Path:
    """The smoke log with its metadata changed or one event added."""
    with open_log(smoke) as log:
        meta = {**log.metadata, **(metadata or {})}
        meta = {k: v for k, v in meta.items() if v is not _DROP and k not in ("format_version",
                                                                            "tool_version")}
        with LogWriter(out, meta, laser_mount=Pose2D(0, 0, 0)) as w:
            if extra is not None:
                w.write_event(extra)
            for record in log.records():
                w.write_record(record)
    return out


_DROP = object()

BAD_METADATA = {
    "world_bounds text": {"world_bounds": "x"},
    "world_bounds nan": {"world_bounds": [0, 0, math.nan, 3]},
    "world_bounds inverted": {"world_bounds": [3, 3, 0, 0]},
    "world_bounds strings": {"world_bounds": ["0", "0", "3", "3"]},
    "world_bounds huge integer": {"world_bounds": [0, 0, 10**400, 3]},
    "robot_radius huge integer": {"robot_radius": 10**400},
    "laser text": {"laser": "x"},
    "mount short": {"laser": {"mount": [0]}},
    "robot_radius text": {"robot_radius": "big"},
    "trials not a list": {"trials": 5},
}
BAD_EVENTS = {
    "trial_start without trial": Event(0, "trial_start", {"start": [0, 0, 0]}),
    "removed numbers": Event(0, "world_change", {"removed": [1, 2], "added": {}}),
    "added not boxes": Event(0, "world_change", {"removed": [], "added": {"a": [1]}}),
    "trial_end text length": Event(0, "trial_end", {"trial": 0, "path_length": "far"}),
    "goal inverted": Event(0, "trial_start", {"trial": 0, "goal": [3, 3, 1, 1]}),
}


@pytest.mark.parametrize("command", ["info", "replay"])
@pytest.mark.parametrize("case", sorted(BAD_METADATA) + sorted(BAD_EVENTS))
def test_malformed_logs_one_line_exit_2(smoke_log: Path, tmp_path: Path, case: str,
                                        command: str) -> None:
    log = tmp_path / "bad.mcap"
    if case in BAD_METADATA:
        _rewrite(smoke_log, log, metadata=BAD_METADATA[case])
    else:
        _rewrite(smoke_log, log, extra=BAD_EVENTS[case])
    args = [command, str(log)] + (["-o", str(tmp_path / "b")] if command == "replay" else [])
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 2, result.output
    assert "bad.mcap" in one_error_line(result)
    assert not (tmp_path / "b").exists()


HEAD = 'format = 1\nname = "x"\n'
WORLD = "[world]\nbounds = [0.0, 0.0, 3.0, 3.0]\n"
TRIAL = "[[trials]]\nstart = [1.0, 1.0, 0.0]\ngoal = [2.0, 2.0, 2.5, 2.5]\n"


@pytest.mark.parametrize(("text", "says"), [
    (HEAD + "a = " + "[" * 1000 + "]" * 1000 + "\n" + WORLD + TRIAL, "nested too deeply"),
    (HEAD + "seed = 1" + "9" * 400 + "\n" + WORLD + TRIAL, "64-bit"),
    (HEAD + WORLD + "[robot]\ndt = 1e-7\n" + TRIAL, "robot.dt"),
    (HEAD + WORLD + "[robot]\ndt = 0.001\n" + TRIAL + "time_limit = 100000.0\n",
     "control steps"),
    (HEAD + WORLD + "[sensors.laser]\nbeams = 10000000\n" + TRIAL, "sensors.laser.beams"),
])
def test_scenarios_out_of_range_are_refused(tmp_path: Path, text: str, says: str) -> None:
    scenario = tmp_path / "s.toml"
    scenario.write_text(text)
    result = CliRunner().invoke(cli, ["record", str(scenario), "-o", str(tmp_path / "o.mcap")])
    assert result.exit_code == 2 and says in one_error_line(result), result.output
    assert not (tmp_path / "o.mcap").exists()


@pytest.mark.parametrize(("args", "says"), [
    (["--every", "inf"], "--every"), (["--every", "1e300"], "--every"),
    (["--every", "nan"], "--every"),
    (["--model", "grid", "--set", "grid_resolution=1e-9"], "[0.005, 100] m"),
    (["--set", "max_far_size=-1"], "(0, 100] m"), (["--set", "rho=2"], "rho"),
])
def test_options_are_range_checked(smoke_log: Path, tmp_path: Path, args, says: str) -> None:
    result = CliRunner().invoke(cli, ["replay", str(smoke_log), "-o", str(tmp_path / "b"),
                                      *args])
    assert result.exit_code == 2 and says in one_error_line(result)


@pytest.mark.parametrize("command", [
    ["info", "{fifo}"], ["replay", "{fifo}", "-o", "{tmp}/b"],
    ["import", "carmen", "{fifo}", "-o", "{tmp}/o.mcap"],
    ["import", "rosbag", "{fifo}", "-o", "{tmp}/o.mcap", "--static-pose", "0,0,0"],
    ["record", "{fifo}", "-o", "{tmp}/o.mcap"],
    ["compare", "{tmp}", "{tmp}", "--rules", "{fifo}"],
])
def test_a_fifo_as_input_is_refused_not_waited_on(tmp_path: Path, command: list[str]) -> None:
    fifo = tmp_path / "input.fifo"
    os.mkfifo(fifo)
    args = [a.format(fifo=fifo, tmp=tmp_path) for a in command]
    out = subprocess.run(PAFART + args, capture_output=True, text=True, timeout=60, check=False)
    assert out.returncode == 2, out.stderr
    lines = error_lines(out.stderr)
    assert len(lines) == 1 and "input.fifo" in lines[0] and "FIFO" in lines[0], out.stderr


def test_info_json_of_a_log_stays_json(smoke_log: Path) -> None:
    result = CliRunner().invoke(cli, ["info", str(smoke_log), "--json"])
    assert json.loads(result.output)["format_version"] == 1
