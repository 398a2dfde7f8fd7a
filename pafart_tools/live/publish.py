"""A robot as foxglove_bridge serves one: a log's laser on ``/scan``, its odometry on
``/odom`` and the laser mount on ``/tf_static`` (sent to each new subscriber, as a latched
topic is), in ROS 2 CDR or ROS 1 encoding. What the bridge's tests and bench record from;
also a way to try ``pafart bridge`` without a robot.

    with Server(port=8765) as server:
        play_log("exp2.mcap", Robot(server), rate=1.0)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..logio import codecs, open_log
from ..logio.contract import Frames
from ..types import Pose2D, Scan, Step
from .bridge import LASER_SCAN, ODOMETRY
from .server import Server, _ros1_store

__all__ = ["Robot", "play_log"]

_TF = "tf2_msgs/msg/TFMessage"


class Robot:
    """``/scan``, ``/odom`` and ``/tf_static`` channels on ``server``; ``ros`` 1 or 2. With
    ``poses="tf"``, the poses go on ``/tf`` (``odom → base``) and there is no ``/odom``."""

    def __init__(self, server: Server, ros: int = 2, frames: Frames = Frames(),  # noqa: B008
                 mount: Pose2D = Pose2D(0.0, 0.0, 0.0), poses: str = "odom") -> None:  # noqa: B008
        if ros not in (1, 2):
            raise ConfigError(f"ros must be 1 or 2, got {ros}")
        if poses not in ("odom", "tf"):
            raise ConfigError(f"poses must be odom or tf, got {poses!r}")
        self.ros, self.frames, self.mount, self.poses = ros, frames, mount, poses
        self.scans = server.channel("/scan", LASER_SCAN, ros)
        self.odometry = server.channel("/odom" if poses == "odom" else "/tf",
                                       ODOMETRY if poses == "odom" else _TF, ros)
        self.tf_static = server.channel("/tf_static", _TF, ros, latched=self._send_mount)
        self.published = 0

    def _send_mount(self) -> None:
        f = self.frames
        if self.ros == 2:
            data = codecs.encode_tf(0, [(f.base, f.laser, self.mount)])
        else:
            data = _ros1_tf(f.base, f.laser, self.mount)
        self.tf_static.log(data, log_time=time.time_ns())

    def publish(self, step: Step) -> None:
        """The step's laser scan and odometry pose, both at its stamp."""
        t, f = step.stamp_ns, self.frames
        if step.laser is not None:
            scan = step.laser._replace(frame_id=f.laser)
            self.scans.log(codecs.encode_laser_scan(scan) if self.ros == 2
                           else _ros1_scan(scan), log_time=t)
            self.published += 1
        if step.odom is not None:
            if self.poses == "tf":
                data = (codecs.encode_tf(t, [(f.odom, f.base, step.odom)]) if self.ros == 2
                        else _ros1_tf(f.odom, f.base, step.odom, t))
            elif self.ros == 2:
                data = codecs.encode_odometry(t, step.odom, f.odom, f.base)
            else:
                data = _ros1_odometry(t, step.odom, f)
            self.odometry.log(data, log_time=t)
            self.published += 1


def play_log(log_path: str | Path, robot: Robot, rate: float = 1.0,
             stop: Callable[[], bool] = lambda: False) -> int:
    """Publish every step of a log, paced at ``rate`` × its own time (0: as fast as
    possible); the number of steps published."""
    if not (rate >= 0 and math.isfinite(rate)):
        raise ConfigError(f"rate must be a finite number >= 0, got {rate}")
    steps = 0
    with open_log(log_path) as log:
        start_wall = first = None
        for record in log.records():
            if stop():
                break
            if not isinstance(record, Step):
                continue
            if first is None:
                first, start_wall = record.stamp_ns, time.monotonic()
            elif rate > 0:
                wait = start_wall + (record.stamp_ns - first) / 1e9 / rate - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
            robot.publish(record)
            steps += 1
    return steps


# ---- ROS 1 (rosbags' Noetic types; only the bench and tests serve ROS 1) ------------------


def _header(T, stamp_ns: int, frame: str):
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    return T["std_msgs/msg/Header"](seq=0, stamp=T["builtin_interfaces/msg/Time"](
        sec=sec, nanosec=nsec), frame_id=frame)


def _ros1_scan(scan: Scan) -> bytes:
    store = _ros1_store()
    T = store.types
    ranges = scan.ranges_m
    n = len(ranges)
    message = T[LASER_SCAN](
        header=_header(T, scan.stamp_ns, scan.frame_id), angle_min=scan.angle_min,
        angle_max=scan.angle_min + scan.angle_increment * (n - 1),
        angle_increment=scan.angle_increment, time_increment=0.0, scan_time=scan.scan_time,
        range_min=scan.range_min, range_max=scan.range_max,
        ranges=ranges.astype(np.float32), intensities=np.zeros(0, np.float32))
    return bytes(store.serialize_ros1(message, LASER_SCAN))


def _pose(T, pose: Pose2D):
    return T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=pose.x, y=pose.y, z=0.0),
        orientation=T["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=math.sin(pose.theta / 2), w=math.cos(pose.theta / 2)))


def _ros1_odometry(stamp_ns: int, pose: Pose2D, frames: Frames) -> bytes:
    store = _ros1_store()
    T = store.types
    zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    message = T[ODOMETRY](
        header=_header(T, stamp_ns, frames.odom), child_frame_id=frames.base,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(T, pose),
                                                       covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero),
            covariance=np.zeros(36)))
    return bytes(store.serialize_ros1(message, ODOMETRY))


def _ros1_tf(parent: str, child: str, pose: Pose2D, stamp_ns: int = 0) -> bytes:
    store = _ros1_store()
    T = store.types
    p = _pose(T, pose)
    transform = T["geometry_msgs/msg/TransformStamped"](
        header=_header(T, stamp_ns, parent), child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=p.position.x, y=p.position.y, z=0.0),
            rotation=p.orientation))
    return bytes(store.serialize_ros1(T[_TF](transforms=[transform]), _TF))
