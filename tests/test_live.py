"""`pafart bridge` and `replay --serve` against real servers and clients: a foxglove-sdk
WebSocket server in this process plays a log as a robot (10 Hz LaserScan and Odometry), the
bridge records it in a separate process; a websockets client watches a served replay. Both ends
are real implementations of the protocol; messages are checked with rosbags' own decoders."""

from __future__ import annotations

import http.server
import json
import math
import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import PAFART, error_lines, one_error_line
from hypothesis import given, settings
from hypothesis import strategies as st

from cli.main import cli
from pafart_tools.errors import LogError
from pafart_tools.live.bridge import bridge, recording_path
from pafart_tools.live.protocol import (
    SUBPROTOCOLS,
    ProtocolError,
    parse_binary,
    parse_text,
    subscribe,
)
from pafart_tools.live.publish import Robot, play_log
from pafart_tools.live.server import Server
from pafart_tools.logio import codecs, open_log
from pafart_tools.logio.writer import LogWriter
from pafart_tools.mapfile import read_snapshots
from pafart_tools.replay import replay
from pafart_tools.types import Pose2D, Scan, Step

_TIMING = {"us_per_point", "us_per_scan", "replay_seconds", "realtime_factor", "peak_rss_mb"}


@contextmanager
def robot_playing(log: Path, ros: int = 2, rate: float = 1.0, poses: str = "odom"
                  ) -> Iterator[Server]:
    """A robot on a free port playing ``log`` at ``rate`` until the block ends."""
    with open_log(log) as reader:
        mount = Pose2D(*reader.metadata["laser"]["mount"])
    done = threading.Event()
    with Server(port=0) as server:
        robot = Robot(server, ros=ros, mount=mount, poses=poses)
        player = threading.Thread(target=play_log, args=(log, robot, rate, done.is_set))
        player.start()
        try:
            yield server
        finally:
            done.set()
            player.join(timeout=30)


def _steps(log: Path) -> dict[int, Step]:
    with open_log(log) as reader:
        return {r.stamp_ns: r for r in reader.records() if isinstance(r, Step)}


def _wait_for(path: Path, process: subprocess.Popen, limit: float = 60) -> None:
    end = time.monotonic() + limit
    while not path.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < end, f"{path} never appeared"
        time.sleep(0.05)


@contextmanager
def bridge_recording(log: Path, out: Path, seconds: float
                     ) -> Iterator[tuple[Server, subprocess.Popen]]:
    """`pafart bridge` in its own process, recording a robot playing ``log`` into ``out``,
    ``seconds`` after its recording file appeared."""
    with robot_playing(log) as server:
        process = subprocess.Popen([*PAFART, "bridge", server.url, "-o", str(out)],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        _wait_for(recording_path(out), process)
        time.sleep(seconds)
        yield server, process


# ---- recording a robot ------------------------------------------------------------------------


@pytest.mark.parametrize("ros", [2, 1])
def test_the_bridge_records_a_robot_scan_for_scan_and_the_log_replays(
        smoke_log: Path, tmp_path: Path, ros: int) -> None:
    out = tmp_path / "live.mcap"
    with robot_playing(smoke_log, ros) as server:
        result = subprocess.run([*PAFART, "bridge", server.url, "-o", str(out), "--duration",
                                 "3"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "scans: /scan" in result.stderr and "poses: odometry /odom" in result.stderr
    assert f"Wrote {out}" in result.stdout and not recording_path(out).exists()
    source, recorded = _steps(smoke_log), _steps(out)
    assert len(recorded) >= 15  # 3 s at 10 Hz, less the connection's start
    for stamp, step in recorded.items():
        original = source[stamp]
        assert np.array_equal(step.laser.ranges_m, original.laser.ranges_m)
        assert step.laser.angle_min == original.laser.angle_min
        assert step.laser.angle_increment == original.laser.angle_increment
        assert step.odom[:2] == original.odom[:2] and step.truth is None
        assert math.isclose(step.odom.theta, original.odom.theta, abs_tol=1e-12)  # quaternion
    with open_log(out) as log:
        meta = log.metadata
    with open_log(smoke_log) as log:
        assert meta["laser"]["mount"] == log.metadata["laser"]["mount"]
    assert meta["source"] == "bridge" and meta["scan_topic"] == "/scan"
    bundle = replay(out, tmp_path / "bundle")
    assert bundle.summary["scans"] == len(recorded)


def test_a_recording_grows_its_bounds_as_the_robot_explores(smoke_log: Path,
                                                            tmp_path: Path) -> None:
    """The bounds are written again whenever they grow (the reader merges the records), so
    every scan point of the log lies inside them, as for an import."""
    out = tmp_path / "live.mcap"
    with robot_playing(smoke_log, rate=20.0) as server:
        summary = bridge(server.url, out, duration=2.5, flush_every=0.2)
    with open_log(out) as log:
        x0, y0, x1, y1 = log.metadata["world_bounds"]
        mount = Pose2D(*log.metadata["laser"]["mount"])
        for step in (r for r in log.records() if isinstance(r, Step)):
            robot, scan = step.odom, step.laser
            ok = np.isfinite(scan.ranges_m)
            a = robot.theta + mount.theta + scan.angles_rad[ok]
            xs = robot.x + scan.ranges_m[ok] * np.cos(a)
            ys = robot.y + scan.ranges_m[ok] * np.sin(a)
            assert (xs >= x0).all() and (xs <= x1).all() and (ys >= y0).all() \
                and (ys <= y1).all()
    assert summary.scans > 30


@pytest.mark.parametrize("ros", [2, 1])
def test_without_odometry_the_poses_come_from_tf(smoke_log: Path, tmp_path: Path,
                                                 ros: int) -> None:
    out = tmp_path / "live.mcap"
    said: list[str] = []
    with robot_playing(smoke_log, ros, rate=5.0, poses="tf") as server:
        summary = bridge(server.url, out, duration=2.0, announce=said.append)
    assert summary.pose_source == "tf odom→base_link" and "poses: tf odom→base_link" in said
    source = _steps(smoke_log)
    recorded = _steps(out)
    assert len(recorded) >= 20
    for stamp, step in recorded.items():
        assert step.odom[:2] == source[stamp].odom[:2]


def test_a_scan_older_than_every_pose_is_dropped_not_given_a_later_pose(tmp_path: Path) -> None:
    """A subscription can take for /scan a message before it takes for /tf: the first scan's
    pose was sent before we listened, and the next pose belongs to the next scan."""
    from pafart_tools.live.bridge import BridgeSummary, _Session
    from pafart_tools.live.protocol import Channel

    types = {"/scan": "sensor_msgs/msg/LaserScan", "/tf": "tf2_msgs/msg/TFMessage"}
    channels = {k: Channel(k, topic, "cdr", name, "ros2msg", codecs.msgdef(name))
                for k, (topic, name) in enumerate(types.items(), start=1)}
    out = tmp_path / "live.mcap"
    session = _Session("ws://robot", out, recording_path(out), BridgeSummary("ws://robot", out),
                       channels, None, None, 1.0)
    ranges = np.linspace(0.5, 3.0, 90)
    for stamp, y, topics in ((1, 0.98, ("/scan",)), (2, 1.01, ("/tf", "/scan")),
                             (3, 1.04, ("/tf", "/scan")), (4, 1.07, ("/tf",))):
        t = stamp * 10**8
        payloads = {"/scan": codecs.encode_laser_scan(Scan(t, ranges, -1.5, 0.03, 0.05, 4.0,
                                                           "laser")),
                    "/tf": codecs.encode_tf(t, [("odom", "base_link", Pose2D(0.0, y, 0.0))])}
        for topic in topics:
            session.handle(1 if topic == "/scan" else 2, t, payloads[topic])
            session.drain()
    session.drain(final=True)
    session.flush()
    session.writer.close()
    steps = _steps(out)
    assert sorted(steps) == [2 * 10**8, 3 * 10**8] and session.summary.unposed == 1
    assert [steps[t].odom.y for t in sorted(steps)] == [1.01, 1.04]


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_ends_the_recording_with_a_whole_log(smoke_log: Path, tmp_path: Path,
                                                      signum: int) -> None:
    out = tmp_path / "live.mcap"
    with bridge_recording(smoke_log, out, 1.0) as (_, process):
        process.send_signal(signum)
        stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 0, stderr
    assert "Traceback" not in stderr and f"Wrote {out}" in stdout
    assert out.exists() and not recording_path(out).exists()
    assert len(_steps(out)) >= 5


def test_a_killed_bridge_leaves_a_recording_that_recover_restores(smoke_log: Path,
                                                                 tmp_path: Path) -> None:
    out = tmp_path / "live.mcap"
    with bridge_recording(smoke_log, out, 2.5) as (_, process):  # two flushes at least
        process.kill()
        process.communicate(timeout=30)
    assert recording_path(out).exists() and not out.exists()
    result = CliRunner().invoke(cli, ["recover", str(recording_path(out)), "-o", str(out)])
    assert result.exit_code == 0, result.output
    steps = _steps(out)
    assert len(steps) >= 10  # the second flushed at least 1.5 s of 10 Hz scans
    assert replay(out, tmp_path / "bundle").summary["scans"] == len(steps)
    again = CliRunner().invoke(cli, ["bridge", "ws://127.0.0.1:9", "-o", str(out)])
    assert again.exit_code == 2 and "pafart recover" in one_error_line(again)  # never replaced


def test_a_lost_connection_keeps_what_came_before_and_says_so(smoke_log: Path,
                                                              tmp_path: Path) -> None:
    out = tmp_path / "live.mcap"
    with bridge_recording(smoke_log, out, 1.0) as (server, process):
        server.close()
        _, stderr = process.communicate(timeout=60)
    assert process.returncode == 2, stderr
    lines = error_lines(stderr)
    assert "Traceback" not in stderr and "connection lost" in lines[-1], stderr
    assert f"kept in {out}" in lines[-1]
    assert len(_steps(out)) >= 5


# ---- what the bridge refuses ------------------------------------------------------------------


def _refused(*args: str) -> str:
    result = CliRunner().invoke(cli, ["bridge", *args])
    assert result.exit_code == 2, result.output
    return one_error_line(result)


def test_no_server_at_the_address(tmp_path: Path) -> None:
    import socket

    closed = socket.socket()  # bound, never listening: nothing answers, nothing else takes it
    closed.bind(("127.0.0.1", 0))
    port = closed.getsockname()[1]
    assert "no server there" in _refused(f"ws://127.0.0.1:{port}", "-o", str(tmp_path / "a"))
    assert "not a WebSocket address" in _refused("http://x", "-o", str(tmp_path / "a"))
    assert "no directory" in _refused(f"ws://127.0.0.1:{port}", "-o", str(tmp_path / "b" / "a"))
    closed.close()
    assert not list(tmp_path.iterdir())


def test_a_web_server_that_is_not_a_websocket_server(tmp_path: Path) -> None:
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args) -> None:
            pass

    httpd = http.server.HTTPServer(("127.0.0.1", 0), Quiet)
    thread = threading.Thread(target=httpd.serve_forever)
    thread.start()
    try:
        line = _refused(f"ws://127.0.0.1:{httpd.server_port}", "-o", str(tmp_path / "a"))
    finally:
        httpd.shutdown()
        thread.join()
        httpd.server_close()
    assert "not a Foxglove WebSocket server" in line


def test_channels_the_bridge_cannot_use(tmp_path: Path) -> None:
    out = str(tmp_path / "a.mcap")
    with Server(port=0) as server:
        server.json_channel("/status", {"type": "object"})
        assert "no sensor_msgs/msg/LaserScan channel; channels: /status" in _refused(
            server.url, "-o", out, "--timeout", "1")
        server.channel("/front/scan", "sensor_msgs/msg/LaserScan")
        server.channel("/rear/scan", "sensor_msgs/msg/LaserScan")
        line = _refused(server.url, "-o", out, "--timeout", "1")
        assert "several sensor_msgs/msg/LaserScan channels (/front/scan, /rear/scan)" in line
        assert "--scan-topic" in line
        assert "no channel /scan" in _refused(server.url, "-o", out, "--scan-topic", "/scan",
                                              "--timeout", "1")
        assert "no nav_msgs/msg/Odometry channel and no /tf" in _refused(
            server.url, "-o", out, "--scan-topic", "/front/scan", "--timeout", "1")
    with Server(port=0) as server:
        from foxglove import Channel, Schema

        Channel("/scan", message_encoding="protobuf", context=server.context, schema=Schema(
            name="sensor_msgs/msg/LaserScan", encoding="protobuf", data=b"\x00"))
        server.channel("/odom", "nav_msgs/msg/Odometry")
        assert "'protobuf'" in _refused(server.url, "-o", out, "--timeout", "1")
    assert not list(tmp_path.iterdir())


# ---- the protocol and the codecs, on hostile bytes ---------------------------------------------

_scalar = st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8)
_json = _scalar | st.lists(_scalar, max_size=4) | st.dictionaries(
    st.text(max_size=8), _scalar | st.lists(_scalar, max_size=3), max_size=4) | st.lists(
    st.dictionaries(st.sampled_from(["id", "topic", "encoding", "schemaName", "schema",
                                     "schemaEncoding"]), _scalar), max_size=3)


@settings(max_examples=150, deadline=None)
@given(st.one_of(_json.map(json.dumps), st.fixed_dictionaries(
    {"op": st.sampled_from(["advertise", "unadvertise", "status", "serverInfo"])},
    optional={"channels": _json, "channelIds": _json, "level": _json, "message": _json,
              "extra": _json}).map(json.dumps), st.text(), st.binary()))
def test_server_text_is_parsed_or_refused_cleanly(text) -> None:
    try:
        op, value = parse_text(text)
    except ProtocolError:
        return
    assert isinstance(op, str)
    if op == "advertise":
        assert all(isinstance(c.topic, str) and isinstance(c.id, int) for c in value)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=40))
def test_binary_frames_are_parsed_or_refused_cleanly(data: bytes) -> None:
    try:
        frame = parse_binary(data)
    except ProtocolError:
        assert not data or (data[0] == 1 and len(data) < 13)
        return
    if data[0] != 1:
        assert frame is None
    else:
        subscription, stamp, payload = frame
        assert int.from_bytes(data[1:5], "little") == subscription
        assert int.from_bytes(data[5:13], "little") == stamp and bytes(payload) == data[13:]


def test_subscribe_and_advertise_round_trip() -> None:
    assert json.loads(subscribe({1: 7, 2: 9})) == {
        "op": "subscribe", "subscriptions": [{"id": 1, "channelId": 7}, {"id": 2, "channelId": 9}]}
    op, (channel,) = parse_text(json.dumps({"op": "advertise", "channels": [
        {"id": 3, "topic": "/scan", "encoding": "ros1", "schemaName": "sensor_msgs/LaserScan",
         "schema": "float32 x"}]}))
    assert (op, channel.type, channel.schema_encoding) == (
        "advertise", "sensor_msgs/msg/LaserScan", "ros1msg")  # as old foxglove_bridges send it


_name = st.text(st.characters(min_codepoint=33, max_codepoint=126), max_size=12)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-1e3, 1e3)] * 2, *[st.floats(0, 50)] * 2), max_size=20),
       _name, _name, st.integers(0, 2**40))
def test_cube_markers_decode_with_rosbags_box_for_box(boxes, frame, ns, stamp) -> None:
    rects = np.array([(x, y, x + w, y + h) for x, y, w, h in boxes]).reshape(-1, 4)
    data = codecs.encode_cube_markers(stamp, frame, ns, rects, (0.1, 0.2, 0.3, 0.4), 0.3)
    markers = codecs.typestore().deserialize_cdr(data, "visualization_msgs/msg/MarkerArray"
                                                 ).markers
    assert markers[0].action == 3 and len(markers) == len(rects) + 1  # DELETEALL, then one each
    for k, (marker, (x0, y0, x1, y1)) in enumerate(zip(markers[1:], rects, strict=True)):
        assert (marker.id, marker.type, marker.action, marker.ns) == (k, 1, 0, ns)
        assert marker.header.frame_id == frame and marker.texture.header.frame_id == frame
        assert (marker.header.stamp.sec, marker.header.stamp.nanosec) == divmod(stamp, 10**9)
        assert marker.pose.position.x == (x0 + x1) / 2 and marker.pose.position.y == (y0 + y1) / 2
        assert marker.scale.x == x1 - x0 and marker.scale.y == y1 - y0
        assert math.isclose(marker.color.a, 0.4, rel_tol=1e-6)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 2**40), *[st.floats(-1e6, 1e6)] * 2,
                          st.floats(-3.14, 3.14)), max_size=12), _name, st.integers(0, 2**40))
def test_paths_decode_with_rosbags_pose_for_pose(poses, frame, stamp) -> None:
    stamps = [p[0] for p in poses]
    data = codecs.encode_path(stamp, frame, stamps, [p[1:] for p in poses])
    path = codecs.typestore().deserialize_cdr(data, "nav_msgs/msg/Path")
    assert path.header.frame_id == frame and len(path.poses) == len(poses)
    for got, (t, x, y, theta) in zip(path.poses, poses, strict=True):
        assert got.header.frame_id == frame
        assert got.header.stamp.sec * 10**9 + got.header.stamp.nanosec == t
        assert (got.pose.position.x, got.pose.position.y) == (x, y)
        q = got.pose.orientation
        assert math.isclose(2 * math.atan2(q.z, q.w), theta, abs_tol=1e-12)


# ---- the writer's recording mode ---------------------------------------------------------------


def test_a_recording_is_kept_on_error_and_never_replaced(smoke_log: Path, tmp_path: Path) -> None:
    out, recording = tmp_path / "a.mcap", tmp_path / "a.mcap.recording"
    step = next(iter(_steps(smoke_log).values()))
    with pytest.raises(RuntimeError), LogWriter(out, {"world_bounds": [0, 0, 1, 1]},
                                                recording=recording) as log:
        log.write_step(step)
        log.flush()
        raise RuntimeError
    assert recording.exists() and not out.exists()
    with pytest.raises(LogError, match="File exists"):
        LogWriter(out, {}, recording=recording).open()
    assert recording.stat().st_size > 0


def test_later_metadata_records_win_key_by_key(tmp_path: Path) -> None:
    out = tmp_path / "a.mcap"
    with LogWriter(out, {"source": "bridge", "world_bounds": [0, 0, 1, 1]}) as log:
        log.update_metadata({"world_bounds": [0, 0, 5, 5]})
    with open_log(out) as log:
        assert log.metadata["source"] == "bridge" and log.metadata["world_bounds"] == [0, 0, 5, 5]


# ---- replay --serve ---------------------------------------------------------------------------


def _watch(url: str, seconds: float) -> dict[str, list]:
    """Subscribe to everything served for ``seconds``; decode each message with rosbags'
    Humble types (not the schema the server sent) or JSON."""
    from websockets.sync.client import connect

    store = codecs.typestore()
    got: dict[str, list] = {}
    with connect(url, subprotocols=list(SUBPROTOCOLS)) as ws:
        channels = {}
        while not channels:
            op, value = parse_text(ws.recv(timeout=10))
            if op == "advertise":
                channels = {c.id: c for c in value}
        ws.send(subscribe({cid: cid for cid in channels}))
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                message = ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except Exception:  # the replay ended and its server with it
                break
            if isinstance(message, str) or (frame := parse_binary(message)) is None:
                continue
            channel = channels[frame[0]]
            data = bytes(frame[2])
            got.setdefault(channel.topic, []).append(
                json.loads(data) if channel.encoding == "json"
                else store.deserialize_cdr(data, channel.schema_name))
    return got


def test_a_served_replay_streams_scans_and_maps_and_writes_the_same_bundle(
        smoke_log: Path, tmp_path: Path) -> None:
    process = subprocess.Popen([*PAFART, "replay", str(smoke_log), "-o",
                                str(tmp_path / "served"), "--serve", "--port", "0", "--rate",
                                "20"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = ""
    while "serving on" not in line:
        line = process.stderr.readline()
        assert line or process.poll() is None, process.communicate()
    url = line.split("serving on ")[1].split()[0]
    got = _watch(url, 60)
    process.communicate(timeout=120)
    assert process.returncode == 0
    scans = got["/scan"]
    assert len(scans) > 100 and all(len(s.ranges) == len(scans[0].ranges) for s in scans)
    assert {t.child_frame_id for m in got["/tf"] for t in m.transforms} == {"base_link", "laser"}
    assert len(got["/map/fars"]) == len(got["/map/metrics"]) == len(got["/map"]) > 10
    for markers, row in zip(got["/map/fars"], got["/map/metrics"], strict=True):
        assert markers.markers[0].action == 3  # DELETEALL, then one cube per FAR
        assert len(markers.markers) - 1 == row["n_categories"]
    assert got["/map"][-1].info.width > 0 and len(got["/path"][-1].poses) > 100
    plain = replay(smoke_log, tmp_path / "plain")
    served = json.loads((tmp_path / "served" / "summary.json").read_text())
    assert {k: v for k, v in served.items() if k not in _TIMING} == \
        {k: v for k, v in plain.summary.items() if k not in _TIMING}
    assert (tmp_path / "served" / "timeseries.csv").read_text() == \
        (tmp_path / "plain" / "timeseries.csv").read_text()
    a, b = (read_snapshots(tmp_path / name / "map.mcap") for name in ("served", "plain"))
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_serve_refuses_a_bad_rate_and_a_port_in_use(smoke_log: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    result = runner.invoke(cli, ["replay", str(smoke_log), "-o", str(tmp_path / "b"), "--serve",
                                 "--rate", "nan"])
    assert result.exit_code == 2 and "--rate must lie in" in one_error_line(result)
    with Server(port=0) as server:
        result = runner.invoke(cli, ["replay", str(smoke_log), "-o", str(tmp_path / "b"),
                                     "--serve", "--port", str(server.port)])
    assert result.exit_code == 2 and "choose another --port" in one_error_line(result)
    assert not (tmp_path / "b").exists()
