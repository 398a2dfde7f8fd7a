"""A clockwise laser (``angle_increment < 0``, as many real lidars publish) is read like its
counter-clockwise twin: the same beams in the other order give the same points, removal
decisions, beam metrics and maps (issue 12: sectors used to come out empty, so PAFARTNA
silently became FARTNA)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from pafart_tools.logio.rosbag import import_rosbag
from pafart_tools.metrics import GroundTruth, beam_metrics
from pafart_tools.models import create_model
from pafart_tools.perception import PerceptionParams, removal_decisions, scan_points
from pafart_tools.record import record
from pafart_tools.replay import replay
from pafart_tools.types import Pose2D, Scan, Step

# Dyadic angles: angle_min + k·increment is exact in both orders, so the twins are the same
# beams bit for bit and any difference in the results is the code's, not rounding's.
STEP = 2.0**-6


def _twins(ranges: np.ndarray, first: int) -> tuple[Scan, Scan]:
    n = len(ranges)
    ccw = Scan(0, ranges, first * STEP, STEP, 0.0, 8.0, "laser")
    cw = Scan(0, ranges[::-1].copy(), (first + n - 1) * STEP, -STEP, 0.0, 8.0, "laser")
    return ccw, cw


boxes = st.lists(st.tuples(st.floats(-4, 4), st.floats(-4, 4), st.floats(0.02, 1.0),
                           st.floats(0.02, 1.0)), min_size=1, max_size=12).map(
    lambda bs: np.array([[x, y, x + w, y + h] for x, y, w, h in bs]))
scans = st.integers(8, 200).flatmap(lambda n: st.tuples(
    st.lists(st.one_of(st.floats(0.05, 7.9), st.just(np.inf)), min_size=n, max_size=n),
    st.integers(-100, 0)))


@settings(max_examples=150, deadline=None)
@given(rects=boxes, scan=scans, sector=st.sampled_from([10.0, 30.0, 90.0]))
def test_removal_decisions_ignore_beam_order(rects, scan, sector) -> None:
    ranges, first = np.array(scan[0]), scan[1]
    ccw, cw = _twins(ranges, first)
    params = PerceptionParams(sector_deg=sector)
    sensor = Pose2D(0.1, -0.2, 0.3)
    assert removal_decisions(rects, cw, sensor, params) == \
        removal_decisions(rects, ccw, sensor, params)


def test_a_clockwise_scan_still_prunes() -> None:
    """A FAR inside one sector's A where every beam passes beyond it: pruned either way."""
    ranges = np.full(30, 5.0)  # 27° of aperture: one sector
    for scan in _twins(ranges, -15):
        decisions = removal_decisions(np.array([[1.0, -0.05, 1.1, 0.05]]), scan, Pose2D(0, 0, 0),
                                      PerceptionParams())
        assert [d.action for d in decisions] == [1], scan.angle_increment


@settings(max_examples=60, deadline=None)
@given(rects=boxes, scan=scans)
def test_points_and_beam_metrics_ignore_beam_order(rects, scan) -> None:
    ranges, first = np.array(scan[0]), scan[1]
    ccw, cw = _twins(ranges, first)
    sensor = Pose2D(0.3, 0.1, -0.7)
    a = scan_points(ccw, sensor, PerceptionParams())
    b = scan_points(cw, sensor, PerceptionParams())
    assert np.array_equal(a[np.lexsort(a.T)], b[np.lexsort(b.T)])
    assert beam_metrics(rects, cw, sensor, 0.05) == \
        pytest.approx(beam_metrics(rects, ccw, sensor, 0.05), nan_ok=True)


@pytest.mark.parametrize("model", ["pafartna", "grid"])
def test_maps_and_truth_ignore_beam_order(smoke_log: Path, model: str) -> None:
    from pafart_tools.logio import open_log

    maps, surfaces = [], []
    for mirror in (False, True):
        with open_log(smoke_log) as log:
            learner = create_model(model, log.metadata["world_bounds"])
            truth = GroundTruth(log.metadata["world_bounds"])
            for record_ in log.records():
                if isinstance(record_, Step) and record_.laser is not None:
                    step = record_
                    if mirror:
                        twin = _mirror(step.laser)
                        assert twin.counter_clockwise().angle_increment > 0
                        step = step._replace(laser=twin)
                    learner.update(step, step.odom)
                    truth.observe(step.laser, step.truth)
                elif not isinstance(record_, Step) and hasattr(record_, "removed"):
                    truth.apply(record_)
        maps.append(learner.rects())
        surfaces.append(truth.surface_points("present"))
    np.testing.assert_allclose(maps[0], maps[1], atol=1e-9)
    assert len(surfaces[0]) == len(surfaces[1])


def _mirror(scan: Scan) -> Scan:
    n = len(scan.ranges_m)
    return scan._replace(ranges_m=scan.ranges_m[::-1].copy(),
                         angle_min=scan.angle_min + scan.angle_increment * (n - 1),
                         angle_increment=-scan.angle_increment)


def _as_ros2_bag(log: Path, bag: Path, clockwise: bool) -> None:
    """The log's scans, odometry and tf as a ROS 2 bag (sqlite3), scans mirrored if asked."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    with open(log, "rb") as f, Writer(bag, version=8) as out:
        connections = {}
        for schema, channel, message in make_reader(f).iter_messages(
                topics=["/scan", "/odom", "/tf", "/tf_static"]):
            kind = schema.name
            if channel.topic not in connections:
                connections[channel.topic] = out.add_connection(channel.topic, kind,
                                                                typestore=store)
            data = message.data
            if channel.topic == "/scan" and clockwise:
                msg = store.deserialize_cdr(data, kind)
                msg.ranges = msg.ranges[::-1].copy()
                msg.angle_min, msg.angle_max = msg.angle_max, msg.angle_min
                msg.angle_increment = -msg.angle_increment
                data = store.serialize_cdr(msg, kind)
            out.write(connections[channel.topic], message.log_time, data)


def test_a_clockwise_bag_prunes_the_removed_object(tmp_path: Path) -> None:
    log = tmp_path / "exp2.mcap"
    record("exp2-object-removed", log)
    removals = {}
    for clockwise in (False, True):
        bag = tmp_path / f"bag-{clockwise}"
        _as_ros2_bag(log, bag, clockwise)
        imported = tmp_path / f"imported-{clockwise}.mcap"
        import_rosbag(bag, imported)
        s = replay(imported, tmp_path / f"b-{clockwise}", every=5.0).summary
        removals[clockwise] = s["pruned"] + s["shrunk"] + s["split"]
    assert removals[False] > 10
    assert removals[True] == removals[False]


def test_a_simulated_clockwise_laser_maps_like_a_counter_clockwise_one(tmp_path: Path) -> None:
    """The simulator's own laser may be clockwise (`sensors.laser.clockwise`): without range
    noise its scans are the same beams reversed, and replay gives the same map and removals."""
    from pafart_tools.scenarios import builtin_scenarios
    from pafart_tools.sim.scenario import parse_scenario

    text = builtin_scenarios()["smoke"].read_text().replace("noise_std = 0.005", "noise_std = 0.0")
    summaries = []
    for clockwise in (False, True):
        sc = parse_scenario(text.replace("[sensors.laser]", f"[sensors.laser]\nclockwise = "
                                         f"{str(clockwise).lower()}"), "smoke")
        assert (sc.laser.angle_increment < 0) == clockwise
        log = tmp_path / f"{clockwise}.mcap"
        record(sc, log)
        summaries.append(replay(log, tmp_path / f"b{clockwise}", every=5.0).summary)
    keys = ("n_categories", "pruned", "shrunk", "split", "false_occupied_area", "rejection")
    assert {k: summaries[1][k] for k in keys} == pytest.approx({k: summaries[0][k] for k in keys})
