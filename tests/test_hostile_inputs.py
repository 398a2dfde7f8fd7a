"""Hostile inputs (issue 13): malformed log metadata and events, scenarios, options and special
files as inputs all end with one line naming the file and what is wrong, exit status 2."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
from collections.abc import Callable
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import PAFART, error_lines, one_error_line

from cli.main import cli
from pafart_tools.errors import LogError
from pafart_tools.logio import LogWriter, open_log
from pafart_tools.types import Event, Pose2D, Step, WorldUpdate


def _rewrite(smoke: Path, out: Path, metadata: dict | None = None,
             extra: Event | WorldUpdate | None = None,
             step: Callable[[Step], Step] | None = None) -> Path:
    """The smoke log with its metadata changed, one event or world update added first, or its
    fifth step changed."""
    with open_log(smoke) as log:
        meta = {**log.metadata, **(metadata or {})}
        meta = {k: v for k, v in meta.items() if v is not _DROP and k not in ("format_version",
                                                                            "tool_version")}
        with LogWriter(out, meta, laser_mount=Pose2D(0, 0, 0)) as w:
            if extra is not None:
                w.write_record(extra)
            steps = 0
            for record in log.records():
                if isinstance(record, Step) and step is not None:
                    steps += 1
                    if steps == 5:
                        record = step(record)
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
    "added inverted": Event(0, "world_change", {"removed": [], "added": {"a": [2, 2, 1, 1]}}),
    # the ground truth's obstacles themselves (/ground_truth/world), which the metrics use
    "obstacle nan": WorldUpdate(0, {"a": (math.nan, 1.0, 2.0, 2.0)}, ()),
    "obstacle inverted": WorldUpdate(0, {"a": (2.0, 2.0, 1.0, 1.0)}, ()),
    "obstacle of no width": WorldUpdate(0, {"a": (1.0, 1.0, 1.0, 2.0)}, ()),
    "obstacle infinite": WorldUpdate(0, {"a": (1.0, 1.0, math.inf, 2.0)}, ()),
    "obstacle 1e300 wide": WorldUpdate(0, {"a": (-1e300, 1.0, 1e300, 2.0)}, ()),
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


def _laser(**fields) -> Callable[[Step], Step]:
    return lambda step: step._replace(laser=step.laser._replace(**fields))


BAD_STEPS = {  # what each refusal says; each once crashed replay or passed as garbage
    "angle_increment nan": (_laser(angle_increment=math.nan), "angle_increment must be 0 or"),
    "angle_increment inf": (_laser(angle_increment=math.inf), "angle_increment must be 0 or"),
    "angle_increment denormal": (_laser(angle_increment=1e-44), "angle_increment must be 0 or"),
    "angle_increment huge": (_laser(angle_increment=1e33), "turn more than twice"),
    "angle_min nan": (_laser(angle_min=math.nan), "angle_min must be finite"),
    "angle_min huge": (_laser(angle_min=1e37), "angle_min must be finite"),
    "range_max nan": (_laser(range_max=math.nan), "0 <= range_min <= range_max"),
    "range_max negative": (_laser(range_max=-1.0), "0 <= range_min <= range_max"),
    "range_min nan": (_laser(range_min=math.nan), "0 <= range_min <= range_max"),
    "range_min past range_max": (_laser(range_min=100.0), "0 <= range_min <= range_max"),
    "odometry nan": (lambda step: step._replace(odom=Pose2D(math.nan, 0.0, 0.0)),
                     "odom pose at t = 0.400 s is not finite"),
    "true pose inf": (lambda step: step._replace(truth=Pose2D(0.0, math.inf, 0.0)),
                      "true pose at t = 0.400 s is not finite"),
    # a heading the writer cannot turn into a quaternion (math.sin(inf) raised in it)
    "odometry heading inf": (lambda step: step._replace(odom=Pose2D(1.0, 1.0, math.inf)),
                             "odom pose at t = 0.400 s is not finite"),
    "true heading inf": (lambda step: step._replace(truth=Pose2D(1.0, 1.0, -math.inf)),
                         "true pose at t = 0.400 s is not finite"),
}


@pytest.mark.parametrize("case", sorted(BAD_STEPS))
def test_a_scan_or_pose_no_code_can_use_is_refused_where_it_is_read(
        smoke_log: Path, tmp_path: Path, case: str) -> None:
    change, says = BAD_STEPS[case]
    log = _rewrite(smoke_log, tmp_path / "bad.mcap", step=change)
    with open_log(log) as reader, pytest.raises(LogError, match=re.escape(says)) as refusal:
        list(reader.records())
    assert str(refusal.value).startswith(f"{log}: ")


def test_a_scan_no_code_can_use_ends_replay_with_one_line(smoke_log: Path, tmp_path: Path) -> None:
    log = _rewrite(smoke_log, tmp_path / "bad.mcap", step=_laser(angle_increment=math.nan))
    result = CliRunner().invoke(cli, ["replay", str(log), "-o", str(tmp_path / "b")])
    assert result.exit_code == 2, result.output
    assert one_error_line(result) == (f"pafart: error: {log}: laser scan at t = 0.400 s: "
                                      "angle_increment must be 0 or finite of at least 1e-06 "
                                      "rad, got nan")
    assert not (tmp_path / "b").exists()


def test_scan_geometry_at_the_edges_of_what_is_taken(smoke_log: Path, tmp_path: Path) -> None:
    """Beams all at one angle (increment 0), no range limit (range_max inf), a scan starting
    nearly four turns round and beams 1.1 microradians apart (the log's float32 holds neither
    limit exactly) are all taken."""
    for fields in ({"angle_increment": 0.0}, {"range_max": math.inf},
                   {"angle_min": -25.0}, {"angle_increment": 1.1e-6}):
        log = _rewrite(smoke_log, tmp_path / "edge.mcap", step=_laser(**fields))
        with open_log(log) as reader:
            assert sum(isinstance(r, Step) for r in reader.records()) > 5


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
    (HEAD + WORLD + "[sensors.laser]\naperture = 1e-9\nbeams = 100\n" + TRIAL,
     "lie closer than the 1e-06 rad"),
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
    (["--model", "grid", "--set", "grid_clamp_min=0.9", "--set", "grid_clamp_max=0.2"],
     "the lower clamp must be below the upper"),
    (["--model", "grid", "--set", "grid_clamp_min=0.5", "--set", "grid_clamp_max=0.5"],
     "grid_clamp_min = 0.5 and grid_clamp_max = 0.5"),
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
