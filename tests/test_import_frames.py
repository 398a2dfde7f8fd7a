"""An imported log keeps what users need from the bag (issue 12): the scan's frame name,
intensities and scan_time, the odometry's frame names, and a map → odom transform so a map
learned in `map` lines up with the log in Foxglove."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Writer
from rosbags.typesys import Stores, get_typestore

from pafart_tools.errors import LogError
from pafart_tools.logio import open_log
from pafart_tools.logio.rosbag import import_rosbag

STORE = get_typestore(Stores.ROS2_HUMBLE)
T = STORE.types


def _header(t: int, frame: str):
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9), frame_id=frame)


def _pose(x: float, y: float, yaw: float):
    return T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                      w=math.cos(yaw / 2)))


def _bag(path: Path, n: int = 20, range_min: float = 0.05) -> None:
    with Writer(path, version=8) as w:
        scan_c = w.add_connection("/front/scan", "sensor_msgs/msg/LaserScan", typestore=STORE)
        odom_c = w.add_connection("/wheel/odom", "nav_msgs/msg/Odometry", typestore=STORE)
        static_c = w.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=STORE)
        mount = T["geometry_msgs/msg/TransformStamped"](
            header=_header(0, "base_footprint"), child_frame_id="base_scan",
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=0.2, y=0.0, z=0.3),
                rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
        w.write(static_c, 1, STORE.serialize_cdr(T["tf2_msgs/msg/TFMessage"](
            transforms=[mount]), "tf2_msgs/msg/TFMessage"))
        for k in range(n):
            t = 10**9 + k * 10**8
            beams = 90
            scan = T["sensor_msgs/msg/LaserScan"](
                header=_header(t, "base_scan"), angle_min=-1.5, angle_max=1.5,
                angle_increment=3.0 / (beams - 1), time_increment=0.0, scan_time=0.1,
                range_min=range_min, range_max=10.0,
                ranges=np.full(beams, 2.0 + 0.01 * k, dtype=np.float32),
                intensities=np.arange(beams, dtype=np.float32) + k)
            w.write(scan_c, t, STORE.serialize_cdr(scan, "sensor_msgs/msg/LaserScan"))
            cov = np.zeros(36)
            odom = T["nav_msgs/msg/Odometry"](
                header=_header(t, "odom_combined"), child_frame_id="base_footprint",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(0.05 * k, 0.0, 0.0),
                                                               covariance=cov),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](
                        linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                        angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
                    covariance=cov))
            w.write(odom_c, t, STORE.serialize_cdr(odom, "nav_msgs/msg/Odometry"))


def test_import_keeps_frames_intensities_and_scan_time(tmp_path: Path) -> None:
    _bag(tmp_path / "bag")
    out = tmp_path / "imported.mcap"
    import_rosbag(tmp_path / "bag", out)
    with open_log(out) as log:
        steps = list(log.steps())
        assert log.metadata["frames"] == {"map": "map", "odom": "odom_combined",
                                          "base": "base_footprint", "laser": "base_scan"}
    assert len(steps) == 20
    for k, step in enumerate(steps):
        assert step.laser.frame_id == "base_scan"
        assert np.array_equal(step.laser.intensities, np.arange(90) + k)
        assert math.isclose(step.laser.scan_time, 0.1, rel_tol=1e-6)
    with AnyReader([out]) as reader:  # an independent reader sees the tf tree a viewer needs
        edges = set()
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic in ("/tf", "/tf_static"):
                edges |= {(t.header.frame_id, t.child_frame_id) for t in msg.transforms}
            if connection.topic == "/odom":
                assert (msg.header.frame_id, msg.child_frame_id) == ("odom_combined",
                                                                     "base_footprint")
    assert edges == {("map", "odom_combined"), ("odom_combined", "base_footprint"),
                     ("base_footprint", "base_scan")}


def test_a_bag_scan_of_a_geometry_no_code_can_use_is_refused_naming_the_bag(
        tmp_path: Path) -> None:
    """A range_min beyond range_max (the log contract's checks, at the import's boundary):
    refused naming the bag and its topic, and no log is left."""
    _bag(tmp_path / "bag", range_min=20.0)
    out = tmp_path / "imported.mcap"
    says = (f"{tmp_path / 'bag'}: /front/scan scan at t = 1.000 s: needs 0 <= range_min <= "
            "range_max, got range_min 20, range_max 10")
    with pytest.raises(LogError, match=f"^{re.escape(says)}$"):
        import_rosbag(tmp_path / "bag", out)
    assert not out.exists()
