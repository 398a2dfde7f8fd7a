"""The log contract: round trips, an independent ROS 2 reader, determinism, atomic writes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import SCENARIOS
from mcap.reader import make_reader

from pafart_tools import LogError
from pafart_tools.logio import LogWriter, codecs, open_log
from pafart_tools.record import record
from pafart_tools.sim import load_scenario, simulate
from pafart_tools.types import Event, Pose2D, Scan, Step, WorldUpdate


def _simulated(name: str = "smoke") -> list:
    return list(simulate(load_scenario(SCENARIOS[name])))


def test_round_trip_gives_back_every_field(smoke_log: Path) -> None:
    expected = _simulated()
    with open_log(smoke_log) as log:
        got = list(log.records())
        assert log.metadata["scenario_name"] == "smoke"
        assert log.metadata["world_bounds"] == [0.0, 0.0, 3.0, 3.0]
        assert log.format_version == 1
    assert len(got) == len(expected)
    for a, b in zip(expected, got, strict=True):
        assert type(a) is type(b) and a.stamp_ns == b.stamp_ns
        if isinstance(a, Step):
            for sa, sb in ((a.laser, b.laser), (a.ir, b.ir)):
                assert np.array_equal(sa.ranges_m.astype(np.float32), sb.ranges_m)
                assert sb.angle_min == np.float32(sa.angle_min)
                assert sb.angle_increment == np.float32(sa.angle_increment)
                assert sb.range_max == np.float32(sa.range_max) and sb.frame_id == sa.frame_id
            for pa, pb in ((a.odom, b.odom), (a.truth, b.truth)):
                assert pa.x == pb.x and pa.y == pb.y
                assert math.isclose(math.cos(pa.theta - pb.theta), 1.0, abs_tol=1e-15)
        elif isinstance(a, WorldUpdate):
            assert a.added == b.added and a.removed == b.removed
        else:
            assert a.kind == b.kind and a.data == b.data


def test_rosbags_anyreader_decodes_the_same_numbers(smoke_log: Path) -> None:
    from rosbags.highlevel import AnyReader

    with open_log(smoke_log) as log:
        ours = list(log.steps())
    with AnyReader([smoke_log], default_typestore=codecs.typestore()) as reader:
        assert {c.topic: c.msgtype for c in reader.connections}["/odom"] == "nav_msgs/msg/Odometry"
        scans = [c for c in reader.connections if c.topic == "/scan"]
        odoms = [c for c in reader.connections if c.topic == "/odom"]
        tfs = [c for c in reader.connections if c.topic == "/tf"]
        decoded_scans = [reader.deserialize(raw, c.msgtype) for c, _, raw in
                         reader.messages(connections=scans)]
        decoded_odom = [reader.deserialize(raw, c.msgtype) for c, _, raw in
                        reader.messages(connections=odoms)]
        decoded_tf = [reader.deserialize(raw, c.msgtype) for c, _, raw in
                      reader.messages(connections=tfs)]
    assert len(decoded_scans) == len(decoded_odom) == len(ours)
    for step, scan, odom, tf in zip(ours, decoded_scans, decoded_odom, decoded_tf, strict=True):
        assert scan.header.stamp.sec * 10**9 + scan.header.stamp.nanosec == step.stamp_ns
        assert scan.header.frame_id == "laser"
        assert np.array_equal(scan.ranges, step.laser.ranges_m.astype(np.float32))
        assert len(scan.intensities) == 0
        p = odom.pose.pose
        assert (p.position.x, p.position.y) == (step.odom.x, step.odom.y)
        assert math.isclose(2 * math.atan2(p.orientation.z, p.orientation.w) % (2 * math.pi),
                            step.odom.theta % (2 * math.pi), abs_tol=1e-12) or \
            math.isclose(math.cos(2 * math.atan2(p.orientation.z, p.orientation.w)
                                  - step.odom.theta), 1.0, abs_tol=1e-15)
        assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
        assert [t.child_frame_id for t in tf.transforms] == ["odom", "base_link"]
        assert tf.transforms[1].transform.translation.x == step.odom.x


def test_hand_codecs_equal_rosbags_serialisation() -> None:
    ts = codecs.typestore()
    scan = Scan(1_500_000_123, np.array([0.5, np.inf, 1.25]), -0.26, 0.01, 0.0, 2.0, "laser")
    decoded = ts.deserialize_cdr(codecs.encode_laser_scan(scan), "sensor_msgs/msg/LaserScan")
    assert decoded.header.stamp.sec == 1 and decoded.header.stamp.nanosec == 500_000_123
    assert decoded.ranges.tolist() == [0.5, math.inf, 1.25]
    assert bytes(ts.serialize_cdr(decoded, "sensor_msgs/msg/LaserScan")) == \
        codecs.encode_laser_scan(scan)
    real = scan._replace(frame_id="base_scan", intensities=np.array([3.0, 0.0, 7.5]),
                         scan_time=0.025)
    raw = codecs.encode_laser_scan(real)
    decoded = ts.deserialize_cdr(raw, "sensor_msgs/msg/LaserScan")
    assert decoded.intensities.tolist() == [3.0, 0.0, 7.5]
    assert bytes(ts.serialize_cdr(decoded, "sensor_msgs/msg/LaserScan")) == raw
    back = codecs.decode_laser_scan(raw)
    assert back.frame_id == "base_scan" and back.intensities.tolist() == [3.0, 0.0, 7.5]
    assert math.isclose(back.scan_time, 0.025, rel_tol=1e-6)
    for frame in ("odom", "o", "odom_frame_long"):
        pose = Pose2D(1.0, -2.0, 0.7)
        raw = codecs.encode_odometry(7, pose, frame_id=frame)
        msg = ts.deserialize_cdr(raw, "nav_msgs/msg/Odometry")
        assert bytes(ts.serialize_cdr(msg, "nav_msgs/msg/Odometry")) == raw
        assert codecs.decode_odometry_pose(raw) == (7, pytest.approx(pose))
        raw = codecs.encode_pose_stamped(9, pose, frame_id=frame)
        msg = ts.deserialize_cdr(raw, "geometry_msgs/msg/PoseStamped")
        assert bytes(ts.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped")) == raw
        raw = codecs.encode_tf(3, [(frame, "base_link", pose), ("odom", frame, pose)])
        msg = ts.deserialize_cdr(raw, "tf2_msgs/msg/TFMessage")
        assert bytes(ts.serialize_cdr(msg, "tf2_msgs/msg/TFMessage")) == raw


def test_bulk_encoders_equal_one_by_one() -> None:
    from pafart_tools.sim.simulator import simulate_batches
    from pafart_tools.types import StepBatch

    batch = next(i for i in simulate_batches(load_scenario(SCENARIOS["exp2-object-removed"]))
                 if isinstance(i, StepBatch))
    steps = batch.steps()
    scans = codecs.encode_laser_scans(batch.laser_template, batch.stamps_ns, batch.laser)
    odom, tf, truth = codecs.encode_motion(batch.stamps_ns, batch.truth, batch.odom)
    ts = codecs.typestore()
    alone, tf_alone = codecs.encode_odometry_many(batch.stamps_ns, batch.odom)  # no truth
    for k, step in enumerate(steps):
        assert scans[k].tobytes() == codecs.encode_laser_scan(step.laser)
        assert odom[k].tobytes() == alone[k].tobytes() == codecs.encode_odometry(step.stamp_ns,
                                                                                 step.odom)
        assert truth[k].tobytes() == codecs.encode_pose_stamped(step.stamp_ns, step.truth)
        transforms = ts.deserialize_cdr(tf[k].tobytes(), "tf2_msgs/msg/TFMessage").transforms
        assert [(t.header.frame_id, t.child_frame_id) for t in transforms] == [
            ("map", "odom"), ("odom", "base_link")]
        assert transforms[1].transform.translation.x == step.odom.x
        assert transforms[0].header.stamp.nanosec == step.stamp_ns % 1_000_000_000
        assert tf_alone[k].tobytes() == codecs.encode_tf(step.stamp_ns, [
            ("odom", "base_link", step.odom)])


def _payloads(path: Path) -> list[tuple[str, int, bytes]]:
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages()]


def test_same_seed_same_payloads_other_seed_other_noise(tmp_path: Path) -> None:
    a, b, c = tmp_path / "a.mcap", tmp_path / "b.mcap", tmp_path / "c.mcap"
    record(SCENARIOS["smoke"], a, seed=3)
    record(SCENARIOS["smoke"], b, seed=3)
    record(SCENARIOS["smoke"], c, seed=4)
    pa, pb, pc = _payloads(a), _payloads(b), _payloads(c)
    assert pa == pb
    assert a.read_bytes() == b.read_bytes()
    scans_a = [d for t, _, d in pa if t == "/scan"]
    scans_c = [d for t, _, d in pc if t == "/scan"]
    assert len(scans_a) == len(scans_c) and scans_a != scans_c


def test_world_markers_match_the_schedule(tmp_path: Path) -> None:
    sc = load_scenario(SCENARIOS["exp3-five-trials"])
    path = tmp_path / "exp3.mcap"
    record(sc, path)
    with open_log(path) as log:
        records = list(log.records(roles={"truth_world", "events"}))
    starts = [r.stamp_ns for r in records if isinstance(r, Event) and r.kind == "trial_start"]
    updates = [r for r in records if isinstance(r, WorldUpdate)]
    expected = [(0, {o.id: o.rect for o in sc.obstacles}, ())]
    for start, trial in zip(starts, sc.trials, strict=True):
        for change in trial.changes:
            expected.append((start + round(change.at * 1e9), {o.id: o.rect for o in change.add},
                             change.remove))
    assert [(u.stamp_ns, u.added, u.removed) for u in updates] == expected


def test_reader_time_window_is_half_open(smoke_log: Path) -> None:
    with open_log(smoke_log) as log:
        stamps = [s.stamp_ns for s in log.scans()]
        window = [s.stamp_ns for s in log.scans(start_ns=stamps[10], stop_ns=stamps[20])]
    assert window == stamps[10:20]


def test_writer_leaves_nothing_on_error(tmp_path: Path) -> None:
    target = tmp_path / "out.mcap"
    with pytest.raises(RuntimeError), LogWriter(target, {"source": "test"}) as log:
        log.write_event(Event(0, "trial_start", {}))
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_writer_refuses_unwritable_directory(tmp_path: Path) -> None:
    with pytest.raises(LogError, match=r"cannot write"):
        LogWriter(tmp_path / "missing" / "out.mcap", {}).open()


def test_reader_refuses_unknown_format_version(tmp_path: Path) -> None:
    from mcap.writer import Writer

    path = tmp_path / "future.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start("ros2", "test")
        w.add_metadata("pafart", {"format_version": "99"})
        w.finish()
    with pytest.raises(LogError, match=r"format version '99'"):
        open_log(path).open()


@pytest.mark.parametrize("content", [b"", b"not an mcap at all", b"\x89MCAP0\r\n" + b"\0" * 40])
def test_reader_refuses_garbage(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    with pytest.raises(LogError, match=r"bad\.mcap"), open_log(path) as log:
        list(log.records())


def test_truncated_log_gives_one_clear_error(tmp_path: Path, smoke_log: Path) -> None:
    path = tmp_path / "cut.mcap"
    path.write_bytes(smoke_log.read_bytes()[: smoke_log.stat().st_size // 2])
    with pytest.raises(LogError, match=r"cut\.mcap"), open_log(path) as log:
        list(log.records())


def test_fast_chunk_path_equals_mcaps_ordered_reader(smoke_log: Path, monkeypatch) -> None:
    import pafart_tools.logio.reader as reader_module

    with open_log(smoke_log) as log:
        fast = list(log.records())
    monkeypatch.setattr(reader_module, "chunks_in_order", lambda summary: None)
    with open_log(smoke_log) as log:
        slow = list(log.records())
    assert len(fast) == len(slow)
    for a, b in zip(fast, slow, strict=True):
        assert type(a) is type(b) and a.stamp_ns == b.stamp_ns
        if isinstance(a, Step):
            assert np.array_equal(a.laser.ranges_m, b.laser.ranges_m) and a.truth == b.truth


def test_goal_mode_log_has_plans_and_partitions(tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    from pafart_tools.types import PartitionCells, Plan

    path = tmp_path / "goal.mcap"
    record(SCENARIOS["smoke-goal"], path)
    with open_log(path) as log:
        records = list(log.records(roles={"plan", "partition"}))
        topics = {t.topic: t.type for t in log.topics()}
    assert topics["/pafart/plan"] == "nav_msgs/msg/Path"
    assert topics["/pafart/partition"] == "visualization_msgs/msg/MarkerArray"
    plans = [r for r in records if isinstance(r, Plan)]
    partitions = [r for r in records if isinstance(r, PartitionCells)]
    assert plans and partitions
    x0, y0, x1, y1 = 0.0, 0.0, 3.0, 3.0
    cells = partitions[-1].cells
    assert math.isclose(((cells[:, 2] - cells[:, 0]) * (cells[:, 3] - cells[:, 1])).sum(),
                        (x1 - x0) * (y1 - y0))
    with AnyReader([path], default_typestore=codecs.typestore()) as reader:
        connections = [c for c in reader.connections if c.topic == "/pafart/plan"]
        first = next(reader.messages(connections=connections))
        message = reader.deserialize(first[2], first[0].msgtype)
    assert np.allclose([(p.pose.position.x, p.pose.position.y) for p in message.poses],
                       plans[0].path)
