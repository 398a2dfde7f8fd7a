"""ROS 1 bags, ROS 2 bag folders and bare ROS 2 MCAP files into ``log.mcap``, via ``rosbags``.

Poses, in order of preference: an Odometry topic, the TF chain ``odom → base_link`` (or
``base_footprint``), or a fixed ``static_pose`` for a sensor that does not move. The laser's
mount comes from ``/tf_static`` when it holds ``base_link → <scan frame>``. Ranges beyond
``range_max`` become ``inf``; readings below ``range_min`` are kept (the map learner treats
them as unreliable, never as free space).

Where rosbags cannot open a ROS 1 bag (a damaged index), its chunks are read in file order
instead (``read_ros1_chunks``); anything else that does not open is one ``LogError``.
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError, LogError
from ..inputs import regular_file
from ..types import Pose2D, Step
from .contract import Frames
from .rosmsg import (
    Extent,
    interpolate_pose,
    odometry_frames,
    odometry_pose,
    robot_transforms,
    scan_from_message,
    stamp_ns,
)
from .validate import check_scan
from .writer import LogWriter

__all__ = ["RosbagSummary", "import_rosbag", "read_ros1_chunks"]


@dataclass
class RosbagSummary:
    scans: int = 0
    pose_source: str = ""
    reader: str = "rosbags"
    scan_topic: str = ""
    topics: dict[str, str] = field(default_factory=dict)
    messages: int = 0  # in the bag, as its index says (0 when read without the index)


# ---- ROS 1 fallback --------------------------------------------------------------------------


def _fields(header: bytes) -> dict[str, bytes]:
    out, at = {}, 0
    while at < len(header):
        (size,) = struct.unpack_from("<I", header, at)
        name, _, value = header[at + 4 : at + 4 + size].partition(b"=")
        out[name.decode()] = value
        at += 4 + size
    return out


def _records(data: bytes) -> Iterator[tuple[dict[str, bytes], bytes]]:
    """Records in order, stopping at the first one whose lengths run past the data (a damaged
    or truncated tail: the chunks before it are still good)."""
    at = 0
    while at + 8 <= len(data):
        (hlen,) = struct.unpack_from("<I", data, at)
        if at + 8 + hlen > len(data):
            return
        (dlen,) = struct.unpack_from("<I", data, at + 4 + hlen)
        if at + 8 + hlen + dlen > len(data):
            return
        yield _fields(data[at + 4 : at + 4 + hlen]), data[at + 8 + hlen : at + 8 + hlen + dlen]
        at += 8 + hlen + dlen


def _lands_on(data: bytes, start: int, target: int) -> bool:
    """Whether header fields parsed from ``start`` end exactly at ``target``."""
    at = start
    while at < target:
        (size,) = struct.unpack_from("<I", data, at)
        if size == 0 or b"=" not in data[at + 4 : at + 4 + size]:
            return False
        at += 4 + size
    return at == target


def _chunk_records(data: bytes) -> Iterator[tuple[dict[str, bytes], bytes]]:
    """Every chunk record, found by its ``op=0x05`` header field rather than by walking the
    records: a record with a wrong length (a damaged index) cannot hide the chunks after it."""
    marker = b"\x04\x00\x00\x00op=\x05"
    at = data.find(marker, 13)
    while at >= 0:
        found = None
        for header in range(at, max(at - 256, 17) - 1, -1):
            if not _lands_on(data, header, at):
                continue
            (hlen,) = struct.unpack_from("<I", data, header - 4)
            end = header + hlen
            if end < at + 8 or end + 4 > len(data):
                continue
            try:
                fields = _fields(data[header:end])
            except (UnicodeDecodeError, struct.error):
                continue
            (dlen,) = struct.unpack_from("<I", data, end)
            if fields.get("op") == b"\x05" and end + 4 + dlen <= len(data):
                found = (fields, data[end + 4 : end + 4 + dlen], end + 4 + dlen)
                break
        if found is None:
            at = data.find(marker, at + 1)
            continue
        yield found[0], found[1]
        at = data.find(marker, found[2])


def read_ros1_chunks(path: Path) -> Iterator[tuple[str, str, int, bytes]]:
    """(topic, ROS 2 type name, bag time ns, raw ROS 1 message) of every message, chunk by
    chunk in file order, without the bag's index."""
    data = path.read_bytes()
    if not data.startswith(b"#ROSBAG V2.0\n"):
        raise LogError(f"{path}: not a ROS 1 bag (no '#ROSBAG V2.0' header)")
    connections: dict[int, tuple[str, str]] = {}

    def messages(records):
        for fields, body in records:
            op = fields.get("op", b"\x00")[0]
            if op == 0x07:
                conn = struct.unpack("<I", fields["conn"])[0]
                info = _fields(body)
                kind = info.get("type", b"").decode()
                pkg, _, name = kind.partition("/")
                connections[conn] = (fields["topic"].decode(), f"{pkg}/msg/{name}")
            elif op == 0x02:
                conn = struct.unpack("<I", fields["conn"])[0]
                sec, nsec = struct.unpack("<II", fields["time"])
                if conn in connections:
                    topic, kind = connections[conn]
                    yield topic, kind, sec * 1_000_000_000 + nsec, body
            elif op == 0x05:
                compression = fields.get("compression", b"none").decode()
                if compression == "bz2":
                    body = bz2.decompress(body)
                elif compression == "lz4":
                    import lz4.frame

                    body = lz4.frame.decompress(body)
                elif compression != "none":
                    raise LogError(f"{path}: unsupported chunk compression {compression!r}")
                yield from messages(_records(body))

    yield from messages(_chunk_records(data))


# ---- reading ---------------------------------------------------------------------------------


def _messages(path: Path, summary: RosbagSummary):
    """(topic, type, time ns, decoded message) from rosbags, or the ROS 1 chunk fallback."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            summary.topics = {c.topic: c.msgtype for c in reader.connections}
            summary.messages = reader.message_count
            for connection, stamp, raw in reader.messages():
                yield connection.topic, connection.msgtype, stamp, \
                    reader.deserialize(raw, connection.msgtype)
        return
    except Exception as exc:  # rosbags raises many kinds on damaged or foreign input
        if not (path.is_file() and path.read_bytes()[:13] == b"#ROSBAG V2.0\n"):
            raise LogError(f"{path}: not a readable ROS bag or ROS 2 MCAP "
                           f"({type(exc).__name__}: {str(exc).strip()[:120]})") from None
    summary.reader = "ros1-chunks"
    store = get_typestore(Stores.ROS1_NOETIC)
    try:
        for topic, kind, stamp, raw in read_ros1_chunks(path):
            summary.topics.setdefault(topic, kind)
            if kind in store.types:
                yield topic, kind, stamp, store.deserialize_ros1(raw, kind)
    except LogError:
        raise
    except Exception as exc:
        raise LogError(f"{path}: damaged ROS 1 bag ({type(exc).__name__}: {exc})") from None


def import_rosbag(path: str | Path, output: str | Path, scan_topic: str | None = None,
                  odom_topic: str | None = None, static_pose: Pose2D | None = None,
                  margin: float = 1.0, progress: Callable[[float], None] | None = None
                  ) -> RosbagSummary:
    """Convert a bag to ``output``; scans and poses are gathered in memory, then written.

    ``progress(fraction)``: reading the bag is the first half, writing the log the second.
    """
    path = Path(path)
    if not path.exists():
        raise LogError(f"{path}: no such file or directory")
    regular_file(path, LogError, directory_ok=True)  # a ROS 2 bag is a folder
    summary = RosbagSummary()
    scans: list[tuple[int, object]] = []
    odom: dict[str, list] = {}
    tf: list[tuple[int, float, float, float]] = []
    mount: dict[str, Pose2D] = {}
    odom_frames: dict[str, tuple[str, str]] = {}  # topic -> (frame, child frame)
    tf_frames: tuple[str, str] | None = None
    for count, (topic, kind, stamp, msg) in enumerate(_messages(path, summary)):
        if progress is not None and count % 500 == 0 and summary.messages:
            progress(0.5 * count / summary.messages)
        if kind == "sensor_msgs/msg/LaserScan" and (scan_topic is None or topic == scan_topic):
            if scan_topic is None and summary.scan_topic and topic != summary.scan_topic:
                continue
            summary.scan_topic = topic
            scans.append((stamp_ns(msg.header) or stamp, msg))
        elif kind == "nav_msgs/msg/Odometry" and (odom_topic is None or topic == odom_topic):
            odom.setdefault(topic, []).append((stamp_ns(msg.header) or stamp,
                                               *odometry_pose(msg)))
            odom_frames.setdefault(topic, odometry_frames(msg))
        elif kind == "tf2_msgs/msg/TFMessage":
            for role, parent, child, t, pose in robot_transforms(msg):
                if role == "pose":
                    tf.append((t or stamp, *pose))
                    tf_frames = tf_frames or (parent, child)
                else:
                    mount[child] = pose
    if not scans:
        topics = ", ".join(f"{t} ({k})" for t, k in summary.topics.items()) or "none"
        wanted = f"on {scan_topic}" if scan_topic else "on any topic"
        raise LogError(f"{path}: no sensor_msgs/LaserScan {wanted}; topics: {topics}")
    frame = scans[0][1].header.frame_id.lstrip("/") or "laser"
    laser_mount = mount.get(frame, Pose2D(0.0, 0.0, 0.0))
    if odom:
        if len(odom) > 1 and odom_topic is None:
            raise ConfigError(f"{path}: several Odometry topics ({', '.join(odom)}); choose one "
                              "with --odom-topic")
        name, rows = next(iter(odom.items()))
        summary.pose_source = f"odometry {name}"
        odom_frame, base_frame = odom_frames[name]
    elif tf:
        rows = tf
        summary.pose_source = f"tf {tf_frames[0]}→{tf_frames[1]}"
        odom_frame, base_frame = tf_frames
    elif static_pose is not None:
        rows = [(0, *static_pose)]
        summary.pose_source = "static pose"
        odom_frame, base_frame = "odom", "base_link"
    else:
        hint = f" (no Odometry on {odom_topic})" if odom_topic else ""
        raise ConfigError(f"{path}: no odometry and no odom→base_link TF{hint}: for a sensor "
                          "that does not move, pass --static-pose x,y,yaw")
    rows = sorted(rows)
    times = np.array([r[0] for r in rows], dtype=np.int64)
    poses = np.array([r[1:] for r in rows], dtype=np.float64)
    placed = []
    extent = Extent()
    for stamp, msg in scans:
        robot = interpolate_pose(times, poses, stamp)
        scan = check_scan(scan_from_message(msg, stamp), summary.scan_topic, stamp, path)
        extent.add(scan, robot, laser_mount)
        placed.append((scan, robot))
    placed.sort(key=lambda sr: sr[0].stamp_ns)
    frames = Frames("map", odom_frame, base_frame, frame)
    meta = {"source": "rosbag", "source_file": path.name, "reader": summary.reader,
            "pose_source": summary.pose_source, "scan_topic": summary.scan_topic,
            "world_bounds": extent.bounds(margin),
            "laser": {"mount": list(laser_mount), "frame_id": frame,
                      "max_range": placed[0][0].range_max},
            "frames": frames._asdict()}
    with LogWriter(output, meta, laser_mount=laser_mount, frames=frames,
                   engine="sdk") as log:
        log.write_static_tf(placed[0][0].stamp_ns, map_to_odom=True)
        for k, (scan, robot) in enumerate(placed):
            log.write_step(Step(scan.stamp_ns, scan, None, robot, None))
            if progress is not None and k % 500 == 0:
                progress(0.5 + 0.5 * k / len(placed))
    summary.scans = len(placed)
    return summary
