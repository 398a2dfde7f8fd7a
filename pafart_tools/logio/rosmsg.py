"""ROS messages (as rosbags decodes them) into the log's types: shared by the bag importer and
the live bridge, so a bag and a live robot become the same log."""

from __future__ import annotations

import math

import numpy as np

from ..types import Pose2D, Scan
from .codecs import _yaw

__all__ = ["BASE_FRAMES", "Extent", "interpolate_pose", "odometry_frames", "odometry_pose",
           "robot_transforms", "scan_from_message", "stamp_ns", "yaw"]

BASE_FRAMES = ("base_link", "base_footprint")


def yaw(q) -> float:
    return _yaw(q.x, q.y, q.z, q.w)


def stamp_ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def scan_from_message(msg, stamp: int) -> Scan:
    """Ranges beyond ``range_max`` and NaN become ``inf`` (no return); readings below
    ``range_min`` are kept (the map learner treats them as unreliable, never as free)."""
    with np.errstate(invalid="ignore"):  # signalling NaNs from a damaged message
        ranges = np.asarray(msg.ranges, dtype=np.float64)
        ranges = np.where(np.isnan(ranges) | (ranges > msg.range_max), np.inf, ranges)
    intensities = np.asarray(msg.intensities, dtype=np.float64)
    return Scan(stamp, ranges, float(msg.angle_min), float(msg.angle_increment),
                float(msg.range_min), float(msg.range_max),
                msg.header.frame_id.lstrip("/") or "laser",
                intensities if len(intensities) == len(ranges) else None, float(msg.scan_time))


def odometry_pose(msg) -> Pose2D:
    p = msg.pose.pose
    return Pose2D(p.position.x, p.position.y, yaw(p.orientation))


def odometry_frames(msg) -> tuple[str, str]:
    """The (odom, base) frame names of an Odometry message; the usual ones where it has none."""
    return (msg.header.frame_id.lstrip("/") or "odom",
            msg.child_frame_id.lstrip("/") or "base_link")


def robot_transforms(msg):
    """The transforms of a TFMessage that a log uses, as ``(kind, parent, child, stamp ns,
    Pose2D)``: kind ``"pose"`` for odom → base_link or base_footprint (the robot's pose),
    ``"mount"`` for base → a sensor (its mount); the others are left out."""
    for t in msg.transforms:
        parent, child = t.header.frame_id.lstrip("/"), t.child_frame_id.lstrip("/")
        kind = "pose" if parent == "odom" and child in BASE_FRAMES else \
            "mount" if parent in BASE_FRAMES else None
        if kind is not None:
            tr = t.transform
            yield (kind, parent, child, stamp_ns(t.header),
                   Pose2D(tr.translation.x, tr.translation.y, yaw(tr.rotation)))


def interpolate_pose(t: np.ndarray, p: np.ndarray, at: int) -> Pose2D:
    """The pose at ``at`` between the poses ``p`` at sorted times ``t``; the nearest end pose
    outside them."""
    if len(t) == 1:
        return Pose2D(*p[0])
    k = int(np.clip(np.searchsorted(t, at), 1, len(t) - 1))
    a = float(np.clip((at - t[k - 1]) / max(t[k] - t[k - 1], 1), 0.0, 1.0))
    if a in (0.0, 1.0):  # at a sample (or beyond the ends): that pose, bit for bit
        return Pose2D(*p[k - 1 if a == 0.0 else k])
    (x0, y0, h0), (x1, y1, h1) = p[k - 1], p[k]
    dh = math.atan2(math.sin(h1 - h0), math.cos(h1 - h0))
    return Pose2D(x0 + a * (x1 - x0), y0 + a * (y1 - y0), h0 + a * dh)


class Extent:
    """The box of every laser position and scan point seen: an import's ``world_bounds``."""

    def __init__(self) -> None:
        self.lo, self.hi = np.full(2, np.inf), np.full(2, -np.inf)

    def add(self, scan: Scan, robot: Pose2D, mount: Pose2D) -> bool:
        """Grow by one placed scan; whether the box grew."""
        c, s = math.cos(robot.theta), math.sin(robot.theta)
        lx = robot.x + c * mount.x - s * mount.y
        ly = robot.y + s * mount.x + c * mount.y
        r = scan.ranges_m
        ok = np.isfinite(r) & (r >= scan.range_min)
        a = robot.theta + mount.theta + scan.angles_rad[ok]
        xs = np.concatenate([[lx], lx + r[ok] * np.cos(a)])
        ys = np.concatenate([[ly], ly + r[ok] * np.sin(a)])
        lo = np.minimum(self.lo, [xs.min(), ys.min()])
        hi = np.maximum(self.hi, [xs.max(), ys.max()])
        grew = bool((lo < self.lo).any() or (hi > self.hi).any())
        self.lo, self.hi = lo, hi
        return grew

    def bounds(self, margin: float) -> list[float]:
        return [float(self.lo[0] - margin), float(self.lo[1] - margin),
                float(self.hi[0] + margin), float(self.hi[1] + margin)]
