"""The robot bridge: CARMEN and ROS bag imports, and replay of real logs."""

from __future__ import annotations

import csv
import gzip
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import cli
from pafart_tools.logio import open_log
from pafart_tools.logio.carmen import CarmenSummary, import_carmen, parse_carmen
from pafart_tools.logio.rosbag import import_rosbag, read_ros1_chunks
from pafart_tools.replay import replay
from pafart_tools.types import Pose2D

REAL = Path(__file__).resolve().parent.parent / "datasets" / "real"
INTEL = REAL / "intel-lab-gfs-corrected" / "intel-corrected.log.gz"
PEOPLE = REAL / "leg-tracker-stationary-people-bag" / "demo_stationary_simple_environment.bag"
CCNY = REAL / "ccny-hokuyo-demo-bag" / "demo.bag"

R5 = " ".join(["1.5"] * 4 + ["81.83"])
LINES = [
    "# a comment",
    "PARAM robot_frontlaser_offset 0.25 nohost 0",
    "PARAM robot_front_laser_max 1.6 nohost 0",
    f"FLASER 5 {R5} 1.0 2.0 0.5 1.0 2.0 0.5 10.0 host 10.0",
    f"RLASER 5 {R5} 1.0 2.0 0.5 1.0 2.0 0.5 11.0 host 11.0",
    "ODOM 1.0 2.0 0.5 0.1 0.0 0.0 12.0 host 12.0",
    f"ROBOTLASER1 0 -1.5708 3.1416 0.7854 8.0 0.01 0 5 {R5} 0 3.0 4.0 1.0 2.9 4.0 1.0 "
    "0.1 0.0 0.5 0.3 0.0 13.0 host 13.0",
    "ODOM 3.0 2.0 0.5 0.1 0.0 0.0 14.0 host 14.0",
    f"RAWLASER1 0 -1.5708 3.1416 0.7854 8.0 0.01 0 5 {R5} 0 13.5 host 13.5",
    "NEFF 100 host 1",
    "FLASER 5 1 2 3 host",  # wrong number of fields
    "ODOM 3.0 2.0",  # truncated
    "FLASER 180 1.0 1.0",  # truncated last line
]


def _write(tmp_path: Path, lines: list[str], gz: bool = False) -> Path:
    path = tmp_path / ("log.clf.gz" if gz else "log.clf")
    text = "\n".join(lines)
    if gz:
        with gzip.open(path, "wt") as f:
            f.write(text)
    else:
        path.write_text(text)
    return path


@pytest.mark.parametrize("gz", [False, True])
def test_carmen_line_types(tmp_path: Path, gz: bool) -> None:
    summary = CarmenSummary()
    records = list(parse_carmen(_write(tmp_path, LINES, gz), summary=summary))
    scans = [r for r in records if not isinstance(r, tuple)]
    assert [s.sensor for s in scans] == ["front", "rear", "robotlaser1", "rawlaser1"]
    assert summary.odometry == 2 and summary.scans == 4
    assert summary.skipped == {"NEFF": 1} and summary.malformed == 3
    assert summary.params["robot_frontlaser_offset"] == "0.25"
    front, rear, robot, raw = scans
    assert front.laser_pose == Pose2D(1.0, 2.0, 0.5) and front.stamp_ns == 10 * 10**9
    assert rear.laser_pose.theta == 0.5 and math.isclose(rear.angle_min, math.pi / 2)
    assert robot.laser_pose == Pose2D(3.0, 4.0, 1.0) and robot.max_range == 8.0
    assert raw.laser_pose is None and math.isclose(raw.angle_min, -1.5708)


def test_carmen_import_poses_and_no_returns(tmp_path: Path) -> None:
    out = tmp_path / "out.mcap"
    summary = import_carmen(_write(tmp_path, LINES), out)
    assert summary.skipped["RLASER (laser offsets not zero)"] == 1
    with open_log(out) as log:
        steps = list(log.steps())
        meta = log.metadata
    assert meta["laser"]["mount"] == [0.25, 0.0, 0.0]
    assert meta["laser"]["max_range"] == 1.6  # from PARAM robot_front_laser_max
    assert len(steps) == 3 and all(s.laser.range_max == np.float32(1.6) for s in steps)
    assert [s.stamp_ns for s in steps] == sorted(s.stamp_ns for s in steps)
    first = steps[0]
    assert np.isinf(first.laser.ranges_m[-1]) and np.all(first.laser.ranges_m[:4] == 1.5)
    # the FLASER pose is the laser's: the robot stands the mount offset behind it
    assert math.isclose(first.odom.x, 1.0 - 0.25 * math.cos(0.5))
    raw = next(s for s in steps if s.stamp_ns == 13_500_000_000)
    assert math.isclose(raw.odom.x, 2.5) and math.isclose(raw.odom.y, 2.0)  # 3/4 of the way
    x0, y0, x1, y1 = meta["world_bounds"]
    assert x0 <= 0.0 < x1 and y0 < 2.0 < y1  # scans and poses, plus a 1 m margin


def test_intel_log_imports_with_its_corrected_poses(tmp_path: Path) -> None:
    out = tmp_path / "intel.mcap"
    summary = import_carmen(INTEL, out)
    expected = []
    with gzip.open(INTEL, "rt") as f:
        for line in f:
            w = line.split()
            if w and w[0] == "FLASER":
                n = int(w[1])
                expected.append((float(w[8 + n]), float(w[2 + n]), float(w[3 + n]),
                                 float(w[4 + n])))
    # the log is in time order; a few FLASER lines of the file are not
    expected = [e[1:] for e in sorted(expected, key=lambda e: e[0])]
    with open_log(out) as log:
        steps = list(log.steps())
    assert summary.scans == len(steps) == 910
    assert {len(s.laser.ranges_m) for s in steps} == {180}
    got = np.array([(s.odom.x, s.odom.y, s.odom.theta) for s in steps])
    expected = np.array(expected)
    assert np.array_equal(got[:, :2], expected[:, :2])
    dtheta = got[:, 2] - expected[:, 2]
    assert np.allclose(np.arctan2(np.sin(dtheta), np.cos(dtheta)), 0.0, atol=1e-12)


def test_people_bag_needs_a_pose_source() -> None:
    result = CliRunner().invoke(cli, ["import", "rosbag", str(PEOPLE), "-o", "/dev/null/x"])
    assert result.exit_code == 2 and "--static-pose" in result.stderr


def test_people_bag_imports_through_rosbags(tmp_path: Path) -> None:
    summary = import_rosbag(PEOPLE, tmp_path / "people.mcap", static_pose=Pose2D(0, 0, 0))
    assert summary.reader == "rosbags" and summary.scans == 1265


def test_damaged_bag_imports_through_the_chunk_fallback(tmp_path: Path) -> None:
    """rosbags cannot open it (its index is damaged); its chunks read in order give all 360."""
    out = tmp_path / "ccny.mcap"
    result = CliRunner().invoke(cli, ["import", "rosbag", str(CCNY), "-o", str(out),
                                      "--static-pose", "0,0,0"])
    assert result.exit_code == 0, result.output
    assert "ros1-chunks" in result.stdout
    with open_log(out) as log:
        steps = list(log.steps())
    assert len(steps) == 360 and len(steps[0].laser.ranges_m) == 681


def test_chunk_fallback_equals_rosbags_on_a_healthy_bag() -> None:
    from rosbags.highlevel import AnyReader

    ours = [(t, stamp) for t, _, stamp, _ in read_ros1_chunks(PEOPLE)]
    with AnyReader([PEOPLE]) as reader:
        theirs = [(c.topic, stamp) for c, stamp, _ in reader.messages()]
    assert ours == theirs


def test_simulator_mcap_round_trips_through_the_ros_import(smoke_log: Path, tmp_path: Path):
    out = tmp_path / "again.mcap"
    summary = import_rosbag(smoke_log, out)
    assert summary.pose_source == "odometry /odom"
    with open_log(smoke_log) as a, open_log(out) as b:
        original, imported = list(a.steps()), list(b.steps())
    assert len(original) == len(imported)
    for x, y in zip(original, imported, strict=True):
        assert x.stamp_ns == y.stamp_ns
        assert np.array_equal(x.laser.ranges_m, y.laser.ranges_m)
        assert math.isclose(x.odom.x, y.odom.x) and math.isclose(x.odom.y, y.odom.y)


@pytest.mark.parametrize("kind", ["carmen", "rosbag"])
@pytest.mark.parametrize("content", [b"", b"this is not a log at all\n",
                                     gzip.compress(b"\x00\xff garbage \x01" * 50, mtime=0)])
def test_bad_input_one_line_exit_2(tmp_path: Path, kind: str, content: bytes) -> None:
    bad = tmp_path / ("bad.bag" if kind == "rosbag" else "bad.clf")
    bad.write_bytes(content)
    out = tmp_path / "out.mcap"
    args = ["import", kind, str(bad), "-o", str(out)]
    if kind == "rosbag":
        args += ["--static-pose", "0,0,0"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 2, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "bad." in lines[0] and "Traceback" not in result.output
    assert not out.exists()


def test_people_replay_pafartna_contradicts_fewer_beams(tmp_path: Path) -> None:
    """People walk past a fixed laser (Class 1, then Class 2 changes): once they have gone,
    fewer beams cross pafartna's map than FARTNA's, which keeps every footstep."""
    log = tmp_path / "people.mcap"
    import_rosbag(PEOPLE, log, static_pose=Pose2D(0, 0, 0))
    late = {}
    for model in ("pafartna", "fartna"):
        run = replay(log, tmp_path / model, model=model)
        with open(run.path / "timeseries.csv") as f:
            rows = list(csv.DictReader(f))
        values = np.array([float(r["beam_contradiction"] or "nan") for r in rows])
        late[model] = np.nanmean(values[3 * len(values) // 4 :])  # the last row predicts none
        assert math.isnan(run.summary["false_occupied_area"])  # no ground truth
        assert run.summary["model_bytes"] < run.summary["grid_bytes_same_area"]
    assert late["pafartna"] < late["fartna"]


R5_OK = " ".join(["1.5"] * 5)


@pytest.mark.parametrize("line", [
    f"FLASER 5 {R5_OK} 1.0 2.0 0.5 1.0 2.0 0.5 2147483648.0 host 10.0",   # stamp >= 2^31 s
    f"FLASER 5 {R5_OK} 1.0 2.0 0.5 1.0 2.0 0.5 -1.0 host 10.0",           # negative stamp
    f"FLASER 5 {R5_OK} 1.0 2.0 0.5 1.0 2.0 0.5 1e300 host 10.0",
    f"FLASER 1e999 {R5_OK} 1.0 2.0 0.5 1.0 2.0 0.5 10.0 host 10.0",       # a count of 1e999
    f"FLASER 5 {R5_OK} 1.0 2.0 1e999 1.0 2.0 0.5 10.0 host 10.0",         # heading 1e999
    "FLASER 5 1.5 nan 1.5 1.5 1.5 1.0 2.0 0.5 1.0 2.0 0.5 10.0 host 10.0",  # a nan range
    "FLASER 5 1.5 abc 1.5 1.5 1.5 1.0 2.0 0.5 1.0 2.0 0.5 10.0 host 10.0",  # a word range
    "FLASER 5 1.5 -2 1.5 1.5 1.5 1.0 2.0 0.5 1.0 2.0 0.5 10.0 host 10.0",   # a negative range
    f"FLASER 5 {R5_OK} nan 2.0 0.5 1.0 2.0 0.5 10.0 host 10.0",           # a nan pose
    f"ROBOTLASER1 0 1e39 3.1416 0.7854 8.0 0.01 0 5 {R5_OK} 0 3.0 4.0 1.0 2.9 4.0 1.0 "
    "0.1 0.0 0.5 0.3 0.0 13.0 host 13.0",                                 # float32 overflow
    f"ROBOTLASER1 0 -1.5 3.1 0.78 1e39 0.01 0 5 {R5_OK} 0 3.0 4.0 1.0 2.9 4.0 1.0 "
    "0.1 0.0 0.5 0.3 0.0 13.0 host 13.0",
    "FLASER 0 1.0 2.0 0.5 1.0 2.0 0.5 10.0 host 10.0",                    # no beams
    f"ROBOTLASER1 0 -1.5 1e-30 0.78 8.0 0.01 0 5 {R5_OK} 0 3.0 4.0 1.0 2.9 4.0 1.0 "
    "0.1 0.0 0.5 0.3 0.0 13.0 host 13.0",                                 # beams 2.5e-31 apart
    # control characters, which str.split (not the number scan) splits at: a word between two
    # ranges, with a number of 17 digits (parsed by float) last on the line, crashed the
    # import; one inside a range read its first half, 1.5, and took the line
    f"FLASER 5 1.5 \x1c\x1c {R5_OK} 1.0 2.0 0.5 1.0 2.0 0.5 10.0 host 10.0000000000000001",
    "FLASER 5 1.5\x0c2.5 1.5 1.5 1.5 1.5 1.0 2.0 0.5 1.0 2.0 0.5 10.0 host 10.0",
])
def test_hostile_carmen_fields_are_skipped_with_their_line(tmp_path: Path, line: str) -> None:
    good = f"FLASER 5 {R5_OK} 1.0 2.0 0.5 1.0 2.0 0.5 11.0 host 11.0"
    path = _write(tmp_path, ["# header", line, good])
    summary = import_carmen(path, tmp_path / "out.mcap")
    assert summary.malformed == 1 and summary.malformed_lines == [2]
    with open_log(tmp_path / "out.mcap") as log:
        steps = list(log.steps())
        bounds = log.metadata["world_bounds"]
    assert len(steps) == 1 and all(math.isfinite(v) for v in bounds)
    assert np.isfinite(steps[0].laser.ranges_m).all()


def _flaser_log(path: Path, scans: int) -> Path:
    ranges = " ".join(["2.5"] * 180)
    path.write_text("".join(f"FLASER 180 {ranges} {k * 0.01:.2f} 0.0 0.0 {k * 0.01:.2f} 0.0 0.0 "
                            f"{k * 0.1:.1f} host {k * 0.1:.1f}\n" for k in range(scans)))
    return path


def test_carmen_import_memory_does_not_grow_with_the_log(tmp_path: Path) -> None:
    """The import streams the file (issue 13 measured 164 MB for the Intel log and 281 MB for
    it ×10): Python's peak allocations grow with the log only until its blocks of lines and the
    reorder buffer (1,024 scans) are full, by 4,000 scans or so, and stay there: 6,000 scans
    and 24,000 peak alike (45 and 51 MB here; with the file read whole, 63 and 226 MB)."""
    import tracemalloc

    import_carmen(_flaser_log(tmp_path / "warm.clf", 10), tmp_path / "warm.mcap")
    peaks = []
    for scans in (6000, 24000):
        source = _flaser_log(tmp_path / f"{scans}.clf", scans)
        tracemalloc.start()
        summary = import_carmen(source, tmp_path / f"{scans}.mcap")
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
        assert summary.scans == scans
    assert peaks[1] < 1.25 * peaks[0], peaks


@pytest.mark.parametrize("content", ["random", "text"])
def test_what_is_not_carmen_is_refused_from_its_first_bytes(tmp_path: Path, content: str) -> None:
    """A big file that is not CARMEN (binary, or text without a CARMEN line in its first
    256 kB) is refused in one line from its head, not read whole first (a 100 MB random file
    took 999 MB and 10 s), and no output is written."""
    bad = tmp_path / "big.clf"
    if content == "random":
        bad.write_bytes(np.random.default_rng(0).integers(0, 256, 4 << 20, dtype=np.uint8)
                        .tobytes())
    else:
        bad.write_text("hello world 1 2 3\n" * (64 << 10) + _flaser_log(tmp_path / "t", 1)
                       .read_text())
    result = CliRunner().invoke(cli, ["import", "carmen", str(bad), "-o",
                                      str(tmp_path / "o.mcap")])
    assert result.exit_code == 2 and result.stderr.count("\n") == 1
    assert "big.clf: not CARMEN text" in result.stderr
    assert not (tmp_path / "o.mcap").exists()


@pytest.mark.parametrize("param", ["robot_frontlaser_offset abc", "robot_frontlaser_offset 1e999",
                                   "robot_rearlaser_offset nan"])
def test_non_numeric_params_the_import_uses_are_refused(tmp_path: Path, param: str) -> None:
    path = _write(tmp_path, [f"PARAM {param} nohost 0",
                             f"FLASER 5 {R5_OK} 1.0 2.0 0.5 1.0 2.0 0.5 11.0 host 11.0"])
    result = CliRunner().invoke(cli, ["import", "carmen", str(path), "-o",
                                      str(tmp_path / "o.mcap")])
    assert result.exit_code == 2 and "PARAM" in result.stderr and "log.clf" in result.stderr
    assert not (tmp_path / "o.mcap").exists()
