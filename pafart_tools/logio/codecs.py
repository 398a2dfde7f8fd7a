"""CDR (ROS 2, little-endian XCDR1) encoders and decoders for the log's hot message types.

Hand-written with ``struct`` because the log is written and read message by message in the hot
loop: on this machine these run several times faster than rosbags' generated serialisers, which
``tests/test_logio.py`` uses as the independent check, field by field. Cold, nested types
(MarkerArray, String) go through rosbags' typestore, see ``_typestore``.

Alignment is relative to the end of the 4-byte encapsulation header; every float64 field is
8-aligned, every other field here is 4-aligned.
"""

from __future__ import annotations

import math
import struct
from functools import cache, lru_cache

import numpy as np
from numba import njit

from ..types import Pose2D, Scan

__all__ = [
    "box_outlines",
    "box_triangles",
    "decode_box_markers",
    "decode_laser_scan",
    "decode_occupancy_grid",
    "decode_occupancy_grid_update",
    "decode_odometry_pose",
    "decode_pose_stamped",
    "decode_triangle_points",
    "encode_box_markers",
    "encode_cube_markers",
    "encode_laser_scan",
    "encode_laser_scans",
    "encode_motion",
    "encode_occupancy_grid",
    "encode_occupancy_grid_update",
    "encode_odometry",
    "encode_odometry_many",
    "encode_path",
    "encode_pose_stamped",
    "encode_tf",
    "encode_triangle_marker",
    "first_marker_action",
    "msgdef",
    "outline_boxes",
    "serialize",
    "triangle_boxes",
    "typestore",
]

_HEADER = b"\x00\x01\x00\x00"
_ZERO36 = (0.0,) * 36


_STAMP = struct.Struct("<iI")
_SCAN_FIELDS = struct.Struct("<7fI")
_POSE = struct.Struct("<7d")
_ODOM_TAIL = struct.Struct("<36d6d36d")  # pose covariance, twist, twist covariance
_ODOM_STILL = _ODOM_TAIL.pack(*([0.0] * 78))


@cache
def _string(text: str, offset: int) -> bytes:
    """CDR string at ``offset`` (4-aligned): length with NUL, bytes, NUL, pad to 4."""
    raw = text.encode() + b"\x00"
    body = struct.pack("<I", len(raw)) + raw
    return body + b"\x00" * (-(offset + len(body)) % 4)


def _pad8(offset: int) -> bytes:
    return b"\x00" * (-offset % 8)


def _quat(theta: float) -> tuple[float, float, float, float]:
    if not math.isfinite(theta):  # written as NaN, which a reader refuses (validate.check_pose)
        return 0.0, 0.0, math.nan, math.nan
    return 0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2)


def _yaw(qx: float, qy: float, qz: float, qw: float) -> float:
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def _header(stamp_ns: int, frame_id: str) -> bytes:
    """std_msgs/Header starting at a 4-aligned offset."""
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    return _STAMP.pack(sec, nsec) + _string(frame_id, 0)


# ---- sensor_msgs/msg/LaserScan --------------------------------------------------------------


def encode_laser_scan(scan: Scan) -> bytes:
    n = len(scan.ranges_m)
    angle_max = scan.angle_min + scan.angle_increment * max(n - 1, 0)
    intensities = np.zeros(0) if scan.intensities is None else scan.intensities
    return b"".join((
        _HEADER,
        _header(scan.stamp_ns, scan.frame_id),
        _SCAN_FIELDS.pack(scan.angle_min, angle_max, scan.angle_increment, 0.0,
                          scan.scan_time, scan.range_min, scan.range_max, n),
        np.asarray(scan.ranges_m, dtype="<f4").tobytes(),
        struct.pack("<I", len(intensities)),
        np.asarray(intensities, dtype="<f4").tobytes(),
    ))


def decode_laser_scan(data: bytes | memoryview) -> Scan:
    buf = memoryview(data)[4:]
    sec, nsec, length = struct.unpack_from("<iII", buf, 0)
    frame = bytes(buf[12 : 12 + length - 1]).decode()
    off = 12 + length
    off += -off % 4
    angle_min, _, increment, _, scan_time, range_min, range_max, n = struct.unpack_from(
        "<7fI", buf, off)
    off += 32
    ranges = np.frombuffer(buf, dtype="<f4", count=n, offset=off).astype(np.float64)
    off += 4 * n
    (m,) = struct.unpack_from("<I", buf, off)
    intensities = np.frombuffer(buf, dtype="<f4", count=m, offset=off + 4).astype(np.float64) \
        if m else None
    return Scan(sec * 1_000_000_000 + nsec, ranges, float(angle_min), float(increment),
                float(range_min), float(range_max), frame, intensities, float(scan_time))


def encode_laser_scans(template: Scan, stamps_ns: np.ndarray, ranges: np.ndarray) -> np.ndarray:
    """``encode_laser_scan`` for many scans sharing ``template``'s angles, limits and frame:
    one row of bytes per message (``rows[k].tobytes()``)."""
    n_beams = ranges.shape[1]
    angle_max = template.angle_min + template.angle_increment * max(n_beams - 1, 0)
    frame = _string(template.frame_id, 0)
    fields = _SCAN_FIELDS.pack(template.angle_min, angle_max, template.angle_increment, 0.0,
                               0.0, template.range_min, template.range_max, n_beams)
    head = len(_HEADER) + _STAMP.size + len(frame) + len(fields)
    return _rows(_HEADER + bytes(_STAMP.size) + frame + fields + bytes(4 * n_beams + 4),
                 [(len(_HEADER), _stamps(stamps_ns)),
                  (head, np.ascontiguousarray(ranges, dtype="<f4"))])


def _rows(template: bytes, fields: list[tuple[int, np.ndarray]]) -> np.ndarray:
    """Messages of one layout as rows: copies of ``template`` with each field's values, one
    row of them per message, written at its offset. Why: one array operation per field,
    where packing and joining each message had cost more than writing it."""
    count = len(fields[0][1])
    rows = np.empty((count, len(template)), dtype=np.uint8)
    rows[:] = np.frombuffer(template, dtype=np.uint8)
    for at, values in fields:
        raw = np.ascontiguousarray(values).view(np.uint8).reshape(count, -1)
        rows[:, at:at + raw.shape[1]] = raw
    return rows


def _stamps(stamps_ns: np.ndarray) -> np.ndarray:
    """builtin_interfaces/Time (sec, nanosec) of each stamp."""
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
    out = np.empty(len(stamps_ns), dtype=[("sec", "<i4"), ("nsec", "<u4")])
    out["sec"], out["nsec"] = stamps_ns // 1_000_000_000, stamps_ns % 1_000_000_000
    return out


def _poses(pose: np.ndarray) -> np.ndarray:
    """geometry_msgs/Pose (position x, y, 0; orientation 0, 0, sin θ/2, cos θ/2) of (n, 3)."""
    out = np.zeros((len(pose), 7), dtype="<f8")
    out[:, 0], out[:, 1] = pose[:, 0], pose[:, 1]
    out[:, 5], out[:, 6] = np.sin(pose[:, 2] / 2), np.cos(pose[:, 2] / 2)
    return out


# ---- nav_msgs/msg/Odometry ------------------------------------------------------------------


def encode_odometry(stamp_ns: int, pose: Pose2D, frame_id: str = "odom",
                    child_frame_id: str = "base_link",
                    velocity: tuple[float, float] = (0.0, 0.0)) -> bytes:
    head = _header(stamp_ns, frame_id)
    child = _string(child_frame_id, 0)
    tail = _ODOM_STILL if velocity == (0.0, 0.0) else _ODOM_TAIL.pack(
        *_ZERO36, velocity[0], 0.0, 0.0, 0.0, 0.0, velocity[1], *_ZERO36)
    return b"".join((_HEADER, head, child, _pad8(len(head) + len(child)),
                     _POSE.pack(pose.x, pose.y, 0.0, *_quat(pose.theta)), tail))


def _skip_header_and_string(buf: memoryview) -> tuple[int, int, str]:
    sec, nsec, length = struct.unpack_from("<iII", buf, 0)
    frame = bytes(buf[12 : 12 + length - 1]).decode()
    off = 12 + length
    off += -off % 4
    return sec * 1_000_000_000 + nsec, off, frame


def decode_odometry_pose(data: bytes | memoryview) -> tuple[int, Pose2D]:
    buf = memoryview(data)[4:]
    stamp, off, _ = _skip_header_and_string(buf)
    (length,) = struct.unpack_from("<I", buf, off)
    off += 4 + length
    off += -off % 8
    x, y, _, qx, qy, qz, qw = struct.unpack_from("<7d", buf, off)
    return stamp, Pose2D(x, y, _yaw(qx, qy, qz, qw))


# ---- geometry_msgs/msg/PoseStamped ----------------------------------------------------------


def encode_pose_stamped(stamp_ns: int, pose: Pose2D, frame_id: str = "map") -> bytes:
    head = _header(stamp_ns, frame_id)
    return b"".join((_HEADER, head, _pad8(len(head)),
                     _POSE.pack(pose.x, pose.y, 0.0, *_quat(pose.theta))))


def decode_pose_stamped(data: bytes | memoryview) -> tuple[int, Pose2D]:
    buf = memoryview(data)[4:]
    stamp, off, _ = _skip_header_and_string(buf)
    off += -off % 8
    x, y, _, qx, qy, qz, qw = struct.unpack_from("<7d", buf, off)
    return stamp, Pose2D(x, y, _yaw(qx, qy, qz, qw))


# ---- tf2_msgs/msg/TFMessage -----------------------------------------------------------------


def encode_tf(stamp_ns: int, transforms: list[tuple[str, str, Pose2D]]) -> bytes:
    """TFMessage of (parent, child, pose of child in parent) planar transforms."""
    parts = [_HEADER, struct.pack("<I", len(transforms))]
    off = 4
    for parent, child, pose in transforms:
        head = _header(stamp_ns, parent)
        name = _string(child, 0)
        off += len(head) + len(name)
        pad = _pad8(off)
        off += len(pad) + 56
        parts += (head, name, pad, _POSE.pack(pose.x, pose.y, 0.0, *_quat(pose.theta)))
    return b"".join(parts)


# ---- nav_msgs/msg/Path ----------------------------------------------------------------------


def encode_path(stamp_ns: int, frame_id: str, stamps_ns: np.ndarray, poses: np.ndarray
                ) -> bytes:
    """A Path of planar poses (n, 3: x, y, theta) at ``stamps_ns``, all in ``frame_id``.

    After the first, every PoseStamped starts 8-aligned and so has one layout: they are
    written as one numpy structured array (a path of thousands of poses in well under a ms).
    """
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    head = _header(stamp_ns, frame_id)
    parts = [_HEADER, head, struct.pack("<I", len(poses))]
    if not len(poses):
        return b"".join(parts)
    name = _string(frame_id, 0)
    h = _STAMP.size + len(name)
    sec, nsec = np.divmod(stamps_ns, 1_000_000_000)
    values = np.zeros((len(poses), 7))
    values[:, 0], values[:, 1] = poses[:, 0], poses[:, 1]
    values[:, 5], values[:, 6] = np.sin(poses[:, 2] / 2), np.cos(poses[:, 2] / 2)
    first_pad = _pad8(len(head) + 4 + h)
    parts += (_STAMP.pack(int(sec[0]), int(nsec[0])), name, first_pad,
              values[0].astype("<f8").tobytes())
    pad = -h % 8
    layout = np.dtype({"names": ["sec", "nsec", "name", "pose"],
                       "formats": ["<i4", "<u4", f"V{len(name)}", ("<f8", 7)],
                       "offsets": [0, 4, 8, h + pad], "itemsize": h + pad + 56})
    rest = np.zeros(len(poses) - 1, dtype=layout)
    rest["sec"], rest["nsec"], rest["pose"] = sec[1:], nsec[1:], values[1:]
    rest["name"] = np.frombuffer(name, dtype=f"V{len(name)}")[0]
    parts.append(rest.tobytes())
    return b"".join(parts)


def encode_motion(stamps_ns: np.ndarray, truth: np.ndarray, odom: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Odometry, TF (map→odom, odom→base_link) and ground-truth PoseStamped for many steps,
    a row of bytes per message.

    truth, odom: (n, 3) x, y, theta. The same bytes as ``encode_odometry``, ``encode_tf`` and
    ``encode_pose_stamped`` one by one, in bulk.
    """
    dtheta = truth[:, 2] - odom[:, 2]
    c, s = np.cos(dtheta), np.sin(dtheta)
    map_odom = np.stack([truth[:, 0] - (c * odom[:, 0] - s * odom[:, 1]),
                         truth[:, 1] - (s * odom[:, 0] + c * odom[:, 1]),
                         np.arctan2(s, c)], 1)
    t, o = _stamps(stamps_ns), _poses(odom)
    odom_msgs, tf_msgs = _odometry_rows(t, o, [("map", _poses(map_odom))])
    map_frame = _string("map", 0)
    truth_pad = _pad8(8 + len(map_frame))
    at = len(_HEADER) + 8 + len(map_frame) + len(truth_pad)
    truth_msgs = _rows(_HEADER + bytes(8) + map_frame + truth_pad + bytes(_POSE.size),
                       [(len(_HEADER), t), (at, _poses(truth))])
    return odom_msgs, tf_msgs, truth_msgs


def encode_odometry_many(stamps_ns: np.ndarray, odom: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Odometry and TF (odom→base_link only) for many steps of a log without ground truth."""
    return _odometry_rows(_stamps(stamps_ns), _poses(odom), [])


def _odometry_rows(t: np.ndarray, o: np.ndarray, before: list[tuple[str, np.ndarray]]
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Odometry (odom → base_link, still) and a TFMessage of the transforms ``before`` (parent
    frame, poses; child odom) then odom → base_link, as rows."""
    odom_frame, base = _string("odom", 0), _string("base_link", 0)
    odom_pad = _pad8(8 + len(odom_frame) + len(base))
    at = len(_HEADER) + 8 + len(odom_frame) + len(base) + len(odom_pad)
    odom_msgs = _rows(_HEADER + bytes(8) + odom_frame + base + odom_pad + bytes(_POSE.size)
                      + _ODOM_STILL, [(len(_HEADER), t), (at, o)])
    template = _HEADER + struct.pack("<I", len(before) + 1)
    fields = []
    for parent, pose in [*before, (None, o)]:
        names = (_string(parent, 0) + odom_frame) if parent is not None else odom_frame + base
        fields.append((len(template), t))
        template += bytes(8) + names
        template += _pad8(len(template) - len(_HEADER))
        fields.append((len(template), pose))
        template += bytes(_POSE.size)
    return odom_msgs, _rows(template, fields)


# ---- visualization_msgs/msg/MarkerArray ------------------------------------------------------


class _Cdr:
    """A little CDR writer with alignment, for the nested marker message."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.stamps: list[int] = []

    def align(self, n: int) -> None:
        self.buf += b"\x00" * (-len(self.buf) % n)

    def pack(self, fmt: str, *values, align: int = 4) -> None:
        self.align(align)
        self.buf += struct.pack("<" + fmt, *values)

    def string(self, text: str) -> None:
        raw = text.encode() + b"\x00"
        self.pack("I", len(raw))
        self.buf += raw

    def header(self, stamp_ns: int, frame_id: str) -> None:
        self.align(4)
        self.stamps.append(len(self.buf))  # where each header's stamp is, for templates
        self.pack("iI", *divmod(stamp_ns, 1_000_000_000))
        self.string(frame_id)


TRIANGLE_LIST, LINE_LIST = 11, 5


def _marker_head(w: _Cdr, stamp_ns: int, frame_id: str, ns: str, marker_id: int,
                 marker_type: int, action: int, position: tuple[float, float, float],
                 scale: tuple[float, float, float],
                 rgba: tuple[float, float, float, float]) -> dict[str, int]:
    """A Marker's fields up to its points (no rotation, no lifetime); the offsets (in
    ``w.buf``) of its id, position x, y and scale x, y."""
    w.header(stamp_ns, frame_id)
    w.string(ns)
    w.align(4)
    at = {"id": len(w.buf)}
    w.pack("iii", marker_id, marker_type, action)
    w.align(8)
    at["x"], at["y"] = len(w.buf), len(w.buf) + 8
    w.pack("7d", *position, 0.0, 0.0, 0.0, 1.0, align=8)
    at["sx"], at["sy"] = len(w.buf), len(w.buf) + 8
    w.pack("3d", *scale, align=8)
    w.pack("4f", *rgba)
    w.pack("iI", 0, 0)  # lifetime: forever
    w.pack("B", 0, align=1)  # frame_locked
    return at


def _marker_tail(w: _Cdr, stamp_ns: int, frame_id: str, text: str) -> None:
    """A Marker's fields after its points, all empty but ``text``."""
    w.pack("I", 0)  # colors
    w.string("")  # texture_resource
    w.header(stamp_ns, frame_id)  # texture (sensor_msgs/CompressedImage)
    w.string("")
    w.pack("I", 0)
    w.pack("I", 0)  # uv_coordinates
    w.string(text)
    w.string("")  # mesh_resource
    w.string("")  # mesh_file.filename
    w.pack("I", 0)  # mesh_file.data
    w.pack("B", 0, align=1)  # mesh_use_embedded_materials


def encode_triangle_marker(stamp_ns: int, frame_id: str, ns: str, marker_id: int,
                           triangles: np.ndarray, rgba: tuple[float, float, float, float],
                           text: str = "", marker_type: int = TRIANGLE_LIST) -> bytes:
    """A MarkerArray of one TRIANGLE_LIST (or LINE_LIST) marker; ``triangles`` is the (k, 3)
    list of vertices in metres.

    One marker per snapshot keeps a map of thousands of boxes cheap to write and to draw.
    """
    w = _Cdr()
    w.pack("I", 1)  # markers
    _marker_head(w, stamp_ns, frame_id, ns, marker_id, marker_type, 0,
                 (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), rgba)
    pts = np.ascontiguousarray(triangles, dtype="<f8").reshape(-1, 3)
    w.pack("I", len(pts))
    if len(pts):
        w.align(8)
        w.buf += pts.tobytes()
    _marker_tail(w, stamp_ns, frame_id, text)
    return _HEADER + bytes(w.buf)


CUBE, ADD, DELETE, DELETEALL = 1, 0, 2, 3


def _cube(w: _Cdr, stamp_ns: int, frame_id: str, ns: str, action: int,
          rgba: tuple[float, float, float, float], height: float) -> dict[str, int]:
    """One CUBE marker at the origin; the offsets (in ``w.buf``) of its id, position x, y and
    scale x, y, for filling in."""
    at = _marker_head(w, stamp_ns, frame_id, ns, 0, CUBE, action, (0.0, 0.0, height / 2),
                      (0.0, 0.0, height), rgba)
    w.pack("I", 0)  # points
    _marker_tail(w, stamp_ns, frame_id, "")
    return at


def _flat_box(w: _Cdr, stamp_ns: int, frame_id: str, ns: str, action: int,
              rgba: tuple[float, float, float, float], z: float) -> dict[str, int]:
    """One TRIANGLE_LIST marker of one box (two triangles, vertices in ``_TRIANGLES`` order,
    none for a DELETE); the offsets of its id and of each vertex's x and y ("v0x" ...)."""
    at = _marker_head(w, stamp_ns, frame_id, ns, 0, TRIANGLE_LIST, action, (0.0, 0.0, 0.0),
                      (1.0, 1.0, 1.0), rgba)
    count = len(_TRIANGLES) if action == ADD else 0
    w.pack("I", count)
    if count:
        w.align(8)
        for k in range(count):
            at[f"v{k}x"], at[f"v{k}y"] = len(w.buf), len(w.buf) + 8
            w.buf += struct.pack("<3d", 0.0, 0.0, z)
    _marker_tail(w, stamp_ns, frame_id, "")
    return at


_TEMPLATES: dict[tuple, tuple[np.ndarray, dict[str, int], int, list[int]]] = {}


def _template(key: tuple, phase: int, write) -> tuple[np.ndarray, dict[str, int], int,
                                                      list[int]]:
    """One marker as ``write`` writes it (at stamp 0) starting at ``phase`` (its offset mod 8):
    its bytes up to where the next marker starts, the offsets of its fields, its trailing
    padding and the offsets of its header stamps. Kept by ``key`` (what, beside the stamp,
    decides the bytes): a replay writes the same few thousands of times."""
    found = _TEMPLATES.get((key, phase))
    if found is None:
        one = _Cdr()
        one.buf += b"\x00" * phase
        at = write(one, 0)
        pad = -len(one.buf) % 4  # to where the next marker's header starts
        one.align(4)
        found = (np.frombuffer(bytes(one.buf[phase:]), np.uint8),
                 {name: where - phase for name, where in at.items()}, pad,
                 [where - phase for where in one.stamps])
        if len(_TEMPLATES) > 256:
            _TEMPLATES.clear()
        _TEMPLATES[key, phase] = found
    return found


def _copies(phase: int, key: tuple, write, columns: list[tuple[tuple[str, ...], np.ndarray]],
            stamp_ns: int) -> bytes:
    """Markers in a row at ``stamp_ns``, the first at ``phase`` (its offset mod 8), each
    ``write``'s template with its fields filled in: ``columns`` pairs field names with a
    (count, len(names)) little-endian array of their values, one row per marker.

    A marker's alignment depends on where it starts, so there is one template per phase the
    markers start at (every field is 4-aligned: the phase and the phase + 4); the trailing
    padding of the last marker is left off. One kernel call (``_fill_markers``): a replay
    writes a few markers per evaluation, and numpy's per-call cost had made that 0.3 ms.
    """
    data = np.concatenate([np.ascontiguousarray(values).view(np.uint8).reshape(len(values), -1)
                           for _, values in columns], axis=1)
    names = tuple((n, values.dtype.itemsize) for group, values in columns for n in group)
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    stamp = np.frombuffer(struct.pack("<iI", sec, nsec), np.uint8)
    made = [_template(key, p, write) for p in (phase, (phase + 4) % 8)]
    (t0, at0, pad0, stamps0), (t1, at1, pad1, stamps1) = made
    return _fill_markers(phase, t0, _columns(tuple(at0.items()), names), np.asarray(stamps0),
                         pad0, t1, _columns(tuple(at1.items()), names), np.asarray(stamps1),
                         pad1, data, stamp).tobytes()


@lru_cache(maxsize=256)
def _columns(at: tuple[tuple[str, int], ...], names: tuple[tuple[str, int], ...]) -> np.ndarray:
    """The template's byte offsets that ``names``' bytes (name, itemsize) fill, in order."""
    where = dict(at)
    return np.concatenate([where[n] + np.arange(size) for n, size in names])


@njit(cache=True)
def _fill_markers(phase, t0, cols0, stamps0, pad0, t1, cols1, stamps1, pad1, data, stamp):
    """``_copies``' bytes: marker i is the template of the phase it starts at (``t0`` at
    ``phase``, ``t1`` 4 further) with row i of ``data`` at its ``cols`` and the stamp at its
    ``stamps``; the next one starts where it ends."""
    total, p = 0, phase
    for _ in range(data.shape[0]):
        size = t0.shape[0] if p == phase else t1.shape[0]
        total += size
        p = (p + size) % 8
    body = np.empty(total, dtype=np.uint8)
    start, p, pad = 0, phase, 0
    for i in range(data.shape[0]):
        first = p == phase
        template = t0 if first else t1
        cols = cols0 if first else cols1
        stamps = stamps0 if first else stamps1
        size = template.shape[0]
        body[start:start + size] = template
        for k in range(cols.shape[0]):
            body[start + cols[k]] = data[i, k]
        for where in stamps:
            body[start + where:start + where + 8] = stamp
        pad = pad0 if first else pad1
        start += size
        p = (p + size) % 8
    return body[:total - pad]


def _marker_array(stamp_ns: int, heads: list, groups: list[tuple]) -> bytes:
    """A MarkerArray of the markers ``heads`` writes one by one, then of each group
    (key, write, columns) filled in by :func:`_copies`."""
    w = _Cdr()
    w.pack("I", len(heads) + sum(len(columns[0][1]) for _, _, columns in groups))
    for write in heads:
        write(w, stamp_ns)
    parts = [bytes(w.buf)]
    for key, write, columns in groups:
        if not len(columns[0][1]):
            continue
        end = sum(map(len, parts))
        parts.append(b"\x00" * (-end % 4))  # a marker's header is 4-aligned
        parts.append(_copies((end + len(parts[-1])) % 8, key, write, columns, stamp_ns))
    return _HEADER + b"".join(parts)


def encode_cube_markers(stamp_ns: int, frame_id: str, ns: str, rects: np.ndarray,
                        rgba: tuple[float, float, float, float], height: float) -> bytes:
    """A MarkerArray that replaces everything drawn before (a DELETEALL marker first) by one
    CUBE per box, id = its row in ``rects``: a map a viewer can pick apart box by box."""
    rects = np.asarray(rects, dtype=np.float64).reshape(-1, 4)
    return _marker_array(stamp_ns,
        [lambda w, t: _cube(w, t, frame_id, ns, DELETEALL, rgba, height)],
        [(("cube", frame_id, ns, rgba, height),
          lambda w, t: _cube(w, t, frame_id, ns, ADD, rgba, height), [
            (("id",), np.arange(len(rects), dtype="<i4")[:, None]),
            (("x", "y", "sx", "sy"), np.concatenate([(rects[:, :2] + rects[:, 2:]) / 2,
                                                     rects[:, 2:] - rects[:, :2]], axis=1)
             .astype("<f8"))])])


def encode_box_markers(stamp_ns: int, frame_id: str, ns: str, ids: np.ndarray,
                       rects: np.ndarray, rgba: tuple[float, float, float, float], z: float,
                       deleted: np.ndarray | None = None, replace: bool = False) -> bytes:
    """A MarkerArray of flat boxes at height z, one TRIANGLE_LIST marker per box with its own
    id, as a change to what a viewer already draws: first a DELETEALL when ``replace``, then a
    DELETE for each of ``deleted``, then an ADD (which replaces a marker of the same id) for
    each box. Vertices hold the corners exactly (vertex 0 is (x0, y0), vertex 2 (x1, y1)), and
    two triangles compress to half the bytes of a CUBE with exact corners beside it."""
    rects = np.asarray(rects, dtype=np.float64).reshape(-1, 4)
    deleted = np.asarray([] if deleted is None else deleted, dtype="<i4").reshape(-1, 1)
    key = (frame_id, ns, rgba, z)
    return _marker_array(stamp_ns,
        [lambda w, t: _flat_box(w, t, frame_id, ns, DELETEALL, rgba, z)] if replace else [],
        [(("delete", *key), lambda w, t: _flat_box(w, t, frame_id, ns, DELETE, rgba, z),
          [(("id",), deleted)]),
         (("add", *key), lambda w, t: _flat_box(w, t, frame_id, ns, ADD, rgba, z),
          [(("id",), np.asarray(ids, dtype="<i4").reshape(-1, 1)),
           (_VERTEX_FIELDS, rects[:, _VERTEX_COLUMNS].astype("<f8"))])])


class _MarkerReader:
    """Walks the Markers of a MarkerArray field by field (CDR alignment from the data's
    start), without building one Python object per point."""

    def __init__(self, data: bytes | memoryview) -> None:
        self.buf = memoryview(data)[4:]
        self.at = 0

    def align(self, n: int) -> None:
        self.at += -self.at % n

    def u32(self) -> int:
        self.align(4)
        (value,) = struct.unpack_from("<I", self.buf, self.at)
        self.at += 4
        return value

    def skip(self, n: int) -> None:
        self.at += n  # a method: ``self.at += self.u32()`` would add to the offset before it

    def skip_string(self) -> None:
        self.skip(self.u32())

    def head(self) -> tuple[int, int, int]:
        """A marker's fields up to its points: (id, type, action)."""
        self.align(4)
        self.at += 8  # header stamp
        self.skip_string()  # frame_id
        self.skip_string()  # ns
        self.align(4)
        found = struct.unpack_from("<iii", self.buf, self.at)
        self.at += 12
        self.align(8)
        self.at += 7 * 8 + 3 * 8  # pose, scale
        self.align(4)
        self.at += 4 * 4 + 8 + 1  # color, lifetime, frame_locked
        return found

    def points(self) -> np.ndarray:
        n = self.u32()
        if n:
            self.align(8)
        points = np.frombuffer(self.buf, dtype="<f8", count=3 * n, offset=self.at)
        self.at += 24 * n
        return points.reshape(n, 3)

    def tail(self) -> None:
        """A marker's fields after its points."""
        self.skip(16 * self.u32())  # colors
        self.skip_string()  # texture_resource
        self.align(4)
        self.at += 8  # texture: header stamp
        self.skip_string()  # its frame_id
        self.skip_string()  # format
        self.skip(self.u32())  # data
        self.skip(8 * self.u32())  # uv_coordinates
        self.skip_string()  # text
        self.skip_string()  # mesh_resource
        self.skip_string()  # mesh_file.filename
        self.skip(self.u32())  # mesh_file.data
        self.at += 1  # mesh_use_embedded_materials


def decode_box_markers(data: bytes | memoryview) -> tuple[bool, np.ndarray, np.ndarray,
                                                           np.ndarray]:
    """What :func:`encode_box_markers` wrote: (replace, deleted ids, added ids, added (n, 4)
    exact boxes from each ADD marker's vertices 0 and 2)."""
    reader = _MarkerReader(data)
    replace, deleted, ids, boxes = False, [], [], []
    for _ in range(reader.u32()):
        marker_id, _, action = reader.head()
        points = reader.points()
        if action == DELETEALL:
            replace, deleted, ids, boxes = True, [], [], []
        elif action == DELETE:
            deleted.append(marker_id)
        elif action == ADD and len(points) == len(_TRIANGLES):
            ids.append(marker_id)
            boxes.append((points[0, 0], points[0, 1], points[2, 0], points[2, 1]))
        else:
            raise ValueError(f"marker {marker_id}: action {action} with {len(points)} points "
                             "is not a box")
        reader.tail()
    return (replace, np.asarray(deleted, dtype=np.int64), np.asarray(ids, dtype=np.int64),
            np.asarray(boxes, dtype=np.float64).reshape(-1, 4))


def first_marker_action(data: bytes | memoryview) -> int | None:
    """The action of a MarkerArray's first marker; None when it has none."""
    reader = _MarkerReader(data)
    if reader.u32() == 0:
        return None
    return reader.head()[2]


def decode_triangle_points(data: bytes | memoryview) -> np.ndarray:
    """The first marker's points of a MarkerArray as an (n, 3) array, without building one
    Python object per point (a grid map has tens of thousands)."""
    reader = _MarkerReader(data)
    if reader.u32() == 0:
        return np.empty((0, 3))
    reader.head()
    return reader.points()


# Which corner each vertex of a box is: (x index, y index) into (x0, y0, x1, y1). Both orders
# start at (x0, y0); the readers below take (x1, y1) from the vertex that holds it.
_OUTLINE = ((0, 1), (2, 1), (2, 1), (2, 3), (2, 3), (0, 3), (0, 3), (0, 1))  # LINE_LIST
_TRIANGLES = ((0, 1), (2, 1), (2, 3), (0, 1), (2, 3), (0, 3))  # TRIANGLE_LIST
_VERTEX_FIELDS = tuple(f"v{k}{axis}" for k in range(len(_TRIANGLES)) for axis in "xy")
_VERTEX_COLUMNS = [c for pair in _TRIANGLES for c in pair]  # a box's columns, vertex by vertex


def _box_vertices(rects: np.ndarray, corners, z: float) -> np.ndarray:
    r = np.asarray(rects, dtype=np.float64).reshape(-1, 4)
    out = np.full((len(r), len(corners), 3), z)
    for k, (ix, iy) in enumerate(corners):
        out[:, k, 0] = r[:, ix]
        out[:, k, 1] = r[:, iy]
    return out.reshape(-1, 3)


def _vertex_boxes(vertices: np.ndarray, corners) -> np.ndarray:
    v = np.asarray(vertices, dtype=np.float64)[:, :2].reshape(-1, len(corners), 2)
    return np.concatenate([v[:, 0], v[:, corners.index((2, 3))]], axis=1)


def box_outlines(rects: np.ndarray, z: float = 0.0) -> np.ndarray:
    """Four line segments per box (x0, y0, x1, y1) for a LINE_LIST: (8·N, 3) vertices."""
    return _box_vertices(rects, _OUTLINE, z)


def outline_boxes(vertices: np.ndarray) -> np.ndarray:
    """The (N, 4) boxes of ``box_outlines``' vertices, exactly."""
    return _vertex_boxes(vertices, _OUTLINE)


def box_triangles(rects: np.ndarray, z: float = 0.0) -> np.ndarray:
    """Two triangles per box (x0, y0, x1, y1) for a TRIANGLE_LIST: (6·N, 3) vertices."""
    return _box_vertices(rects, _TRIANGLES, z)


def triangle_boxes(vertices: np.ndarray) -> np.ndarray:
    """The (N, 4) boxes of ``box_triangles``' vertices, exactly."""
    return _vertex_boxes(vertices, _TRIANGLES)


# ---- nav_msgs/msg/OccupancyGrid ------------------------------------------------------------


def encode_occupancy_grid(stamp_ns: int, frame_id: str, resolution: float,
                          origin: tuple[float, float], grid: np.ndarray) -> bytes:
    """A (height, width) int8 grid, row 0 at ``origin`` (its lower-left corner)."""
    m = typestore().types
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    stamp = m["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
    pose = m["geometry_msgs/msg/Pose"](
        position=m["geometry_msgs/msg/Point"](x=float(origin[0]), y=float(origin[1]), z=0.0),
        orientation=m["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
    height, width = grid.shape
    message = m["nav_msgs/msg/OccupancyGrid"](
        header=m["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id),
        info=m["nav_msgs/msg/MapMetaData"](map_load_time=stamp, resolution=float(resolution),
                                           width=width, height=height, origin=pose),
        data=np.ascontiguousarray(grid, dtype=np.int8).reshape(-1))
    return serialize(message, "nav_msgs/msg/OccupancyGrid")


def decode_occupancy_grid(data: bytes | memoryview) -> tuple[float, tuple[float, float],
                                                              np.ndarray]:
    """Resolution, origin (x, y) and the (height, width) int8 grid of an OccupancyGrid."""
    msg = typestore().deserialize_cdr(bytes(data), "nav_msgs/msg/OccupancyGrid")
    info = msg.info
    grid = np.asarray(msg.data, dtype=np.int8).reshape(info.height, info.width)
    return float(info.resolution), (info.origin.position.x, info.origin.position.y), grid


# ---- map_msgs/msg/OccupancyGridUpdate ------------------------------------------------------

# Not among rosbags' stored types; the definition is map_msgs' (the same in ROS 1 and 2).
_GRID_UPDATE = "map_msgs/msg/OccupancyGridUpdate"
_GRID_UPDATE_MSG = """std_msgs/Header header
int32 x
int32 y
uint32 width
uint32 height
int8[] data
"""


_GRID_UPDATE_FIELDS = struct.Struct("<iiIII")  # x, y, width, height, and the data's length


def encode_occupancy_grid_update(stamp_ns: int, frame_id: str, x: int, y: int,
                                 cells: np.ndarray) -> bytes:
    """New values for the (height, width) cells whose lower-left cell is column ``x``, row
    ``y`` of the grid last sent whole (nav2's costmap and RViz's Map display apply these)."""
    height, width = cells.shape
    head = _HEADER + _STAMP.pack(*divmod(stamp_ns, 1_000_000_000)) + _string(frame_id, 8)
    return b"".join((head, _GRID_UPDATE_FIELDS.pack(x, y, width, height, width * height),
                     np.ascontiguousarray(cells, dtype=np.int8).tobytes()))


def decode_occupancy_grid_update(data: bytes | memoryview) -> tuple[int, int, np.ndarray]:
    """Column and row of the lower-left cell, and the (height, width) int8 cells."""
    msg = typestore().deserialize_cdr(bytes(data), _GRID_UPDATE)
    cells = np.asarray(msg.data, dtype=np.int8).reshape(msg.height, msg.width)
    return int(msg.x), int(msg.y), cells


# ---- schemas and cold types -----------------------------------------------------------------


@cache
def typestore():
    """rosbags' ROS 2 Humble type store, with map_msgs' OccupancyGridUpdate: schema texts and
    the cold message types."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(_GRID_UPDATE_MSG, _GRID_UPDATE))
    return store


@cache
def msgdef(typename: str) -> str:
    """The ros2msg schema text (with its dependencies) that MCAP stores for ``typename``."""
    return typestore().generate_msgdef(typename, ros_version=2)[0]


def serialize(message: object, typename: str) -> bytes:
    return bytes(typestore().serialize_cdr(message, typename))
