"""CARMEN logs (``.clf``/``.log``, optionally gzipped) into ``log.mcap``.

Lines read (old and new formats; fields per the CARMEN logger documentation):

    FLASER n r1..rn x y theta odom_x odom_y odom_theta timestamp host logger_timestamp
    RLASER (same as FLASER; the rear laser looks backwards)
    ROBOTLASER1 type start fov res max_range accuracy remission_mode n r1..rn m v1..vm
                laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv fwd side turn
                timestamp host logger_timestamp
    RAWLASER1..4 type start fov res max_range accuracy remission_mode n r1..rn m v1..vm
                timestamp host logger_timestamp           (pose: interpolated from ODOM)
    ODOM x y theta tv rv accel timestamp host logger_timestamp
    PARAM name value [host timestamp]                      (robot_frontlaser_offset, ...)

The pose of a scan comes from its own line (FLASER and ROBOTLASER1 carry the corrected laser
pose) or is interpolated from ODOM. Ranges at or beyond the maximum range become ``inf``.
Unknown message types, and lines that do not parse, are skipped and counted.
"""

from __future__ import annotations

import gzip
import math
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import LogError
from ..types import Pose2D, Scan, Step
from .writer import LogWriter

__all__ = ["CarmenScan", "CarmenSummary", "import_carmen", "parse_carmen"]

DEFAULT_MAX_RANGE = 80.0  # m: SICK logs mark no return with 81.83
_OLD_LASERS = {"FLASER": "front", "RLASER": "rear"}


@dataclass(frozen=True)
class CarmenScan:
    stamp_ns: int
    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    max_range: float
    laser_pose: Pose2D | None  # world pose of the laser, when the line carries it
    sensor: str


@dataclass
class CarmenSummary:
    scans: int = 0
    odometry: int = 0
    skipped: Counter = field(default_factory=Counter)  # message type -> lines skipped
    malformed: int = 0
    params: dict[str, str] = field(default_factory=dict)


def _open_text(path: Path):
    with open(path, "rb") as f:
        magic = f.read(2)
    if magic == b"\x1f\x8b":
        return gzip.open(path, "rt", encoding="utf-8", errors="replace")
    return open(path, encoding="utf-8", errors="replace")


def _stamp(text: str) -> int:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError("timestamp")
    return round(value * 1e9)


def _parse_line(words: list[str], max_range: float, summary: CarmenSummary):
    kind = words[0]
    if kind in _OLD_LASERS:
        n = int(words[1])
        if len(words) != n + 11:
            raise ValueError("field count")
        ranges = np.array(list(map(float, words[2 : 2 + n])))
        x, y, th = (float(v) for v in words[2 + n : 5 + n])
        fov = math.pi
        start = -fov / 2
        if kind == "RLASER":
            th += math.pi
        return CarmenScan(_stamp(words[8 + n]), ranges, start, fov / max(n - 1, 1),
                          max_range, Pose2D(x, y, th), _OLD_LASERS[kind])
    if kind == "ROBOTLASER1" or kind.startswith("RAWLASER"):
        start, fov, res, laser_max = (float(v) for v in words[2:6])
        n = int(words[8])
        ranges = np.array(list(map(float, words[9 : 9 + n])))
        m = int(words[9 + n])
        rest = words[10 + n + m :]
        limit = min(laser_max, max_range) if laser_max > 0 else max_range
        increment = res if n < 2 else fov / (n - 1)
        if kind == "ROBOTLASER1":
            if len(rest) != 14:
                raise ValueError("field count")
            pose = Pose2D(*(float(v) for v in rest[0:3]))
            return CarmenScan(_stamp(rest[11]), ranges, start, increment, limit, pose,
                              "robotlaser1")
        if len(rest) != 3:
            raise ValueError("field count")
        return CarmenScan(_stamp(rest[0]), ranges, start, increment, limit, None, kind.lower())
    if kind == "ODOM":
        if len(words) != 10:
            raise ValueError("field count")
        x, y, th = (float(v) for v in words[1:4])
        return ("odom", _stamp(words[7]), Pose2D(x, y, th))
    if kind == "PARAM":
        if len(words) < 3:
            raise ValueError("field count")
        summary.params[words[1]] = words[2]
        return None
    summary.skipped[kind] += 1
    return None


def parse_carmen(path: str | Path, max_range: float = DEFAULT_MAX_RANGE,
                 summary: CarmenSummary | None = None, odometry: list[str] | None = None
                 ) -> Iterator[CarmenScan | tuple]:
    """Yield scans and ("odom", stamp_ns, pose) records in file order, streaming.

    With ``odometry`` given, ODOM lines are appended to it unparsed instead (parse them later
    with ``parse_odometry``, only if some scan needs them).
    """
    path = Path(path)
    summary = summary if summary is not None else CarmenSummary()
    try:
        f = _open_text(path)
    except OSError as exc:
        raise LogError(f"{path}: cannot open: {exc.strerror or exc}") from None
    try:
        with f:
            for line in f:
                if odometry is not None and line.startswith("ODOM "):
                    odometry.append(line)
                    summary.odometry += 1
                    continue
                words = line.split()
                if not words or words[0].startswith("#"):
                    continue
                try:
                    record = _parse_line(words, max_range, summary)
                except (ValueError, IndexError):
                    summary.malformed += 1
                    continue
                if isinstance(record, CarmenScan):
                    summary.scans += 1
                elif record is not None:
                    summary.odometry += 1
                if record is not None:
                    yield record
    except (OSError, EOFError, gzip.BadGzipFile) as exc:
        raise LogError(f"{path}: not a readable CARMEN log ({exc})") from None


def parse_odometry(lines: list[str], summary: CarmenSummary) -> tuple[np.ndarray, np.ndarray]:
    """ODOM lines -> (stamps_ns sorted, poses (n, 3)); malformed lines are counted."""
    stamps, poses = [], []
    for line in lines:
        try:
            record = _parse_line(line.split(), DEFAULT_MAX_RANGE, summary)
        except (ValueError, IndexError):
            summary.malformed += 1
            summary.odometry -= 1
            continue
        stamps.append(record[1])
        poses.append(record[2])
    order = np.argsort(np.array(stamps, dtype=np.int64), kind="stable")
    return (np.array(stamps, dtype=np.int64)[order],
            np.array(poses, dtype=np.float64).reshape(-1, 3)[order])


def _interpolate(stamps: np.ndarray, poses: np.ndarray, t: int) -> Pose2D | None:
    if len(stamps) == 0:
        return None
    k = int(np.searchsorted(stamps, t))
    if k == 0 or k == len(stamps):
        x, y, th = poses[min(k, len(stamps) - 1)]
        return Pose2D(x, y, th)
    t0, t1 = stamps[k - 1], stamps[k]
    a = 0.0 if t1 == t0 else (t - t0) / (t1 - t0)
    (x0, y0, h0), (x1, y1, h1) = poses[k - 1], poses[k]
    dh = math.atan2(math.sin(h1 - h0), math.cos(h1 - h0))
    return Pose2D(x0 + a * (x1 - x0), y0 + a * (y1 - y0), h0 + a * dh)


def import_carmen(path: str | Path, output: str | Path, max_range: float = DEFAULT_MAX_RANGE,
                  margin: float = 1.0, progress: Callable[[int], None] | None = None
                  ) -> CarmenSummary:
    """Convert a CARMEN log to ``output``.

    The log is parsed once into memory (a scan is a few kB), since RAWLASER poses need the
    ODOM lines that follow them and the world bounds need every scan before writing.
    """
    path = Path(path)
    summary = CarmenSummary()
    odometry: list[str] = []
    scans = [r for r in parse_carmen(path, max_range, summary, odometry)
             if isinstance(r, CarmenScan)]
    if not scans:
        raise LogError(f"{path}: no laser lines (FLASER, RLASER, ROBOTLASER1, RAWLASER) found"
                       f" ({summary.malformed} malformed line(s))")
    if any(r.laser_pose is None for r in scans):
        stamps, poses = parse_odometry(odometry, summary)
    else:
        stamps, poses = np.empty(0, dtype=np.int64), np.empty((0, 3))
    offset = float(summary.params.get("robot_frontlaser_offset", 0.0) or 0.0)
    front = Pose2D(offset, 0.0, 0.0)
    placed: list[tuple[CarmenScan, Pose2D]] = []
    lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
    for record in scans:
        if record.laser_pose is not None:
            lp = record.laser_pose
            c, s = math.cos(lp.theta), math.sin(lp.theta)
            robot = Pose2D(lp.x - c * offset, lp.y - s * offset, lp.theta)
            laser = lp
        else:
            robot = _interpolate(stamps, poses, record.stamp_ns)
            if robot is None:
                continue
            laser = _compose(robot, front)
        _grow_bounds(record, laser, lo, hi)
        placed.append((record, robot))
    if not placed:
        raise LogError(f"{path}: no scan has a pose (no FLASER/ROBOTLASER1 pose, no ODOM)")
    bounds = [float(lo[0] - margin), float(lo[1] - margin), float(hi[0] + margin),
              float(hi[1] + margin)]
    meta = {"source": "carmen", "source_file": path.name, "world_bounds": bounds,
            "laser": {"mount": [offset, 0.0, 0.0], "max_range": max_range, "frame_id": "laser"},
            "carmen_params": summary.params}
    with LogWriter(output, meta, laser_mount=front) as log:
        log.write_static_tf(placed[0][0].stamp_ns)
        for k, (record, robot) in enumerate(placed):
            ranges = np.where(record.ranges >= record.max_range, np.inf, record.ranges)
            scan = Scan(record.stamp_ns, ranges, record.angle_min, record.angle_increment, 0.0,
                        record.max_range, "laser")
            log.write_step(Step(record.stamp_ns, scan, None, robot, None))
            if progress is not None and k % 500 == 0:
                progress(k)
    return summary


def _compose(robot: Pose2D, mount: Pose2D) -> Pose2D:
    c, s = math.cos(robot.theta), math.sin(robot.theta)
    return Pose2D(robot.x + c * mount.x - s * mount.y, robot.y + s * mount.x + c * mount.y,
                  robot.theta + mount.theta)


def _grow_bounds(record: CarmenScan, pose: Pose2D, lo: np.ndarray, hi: np.ndarray) -> None:
    r = record.ranges
    ok = np.isfinite(r) & (r < record.max_range)
    a = pose.theta + record.angle_min + record.angle_increment * np.arange(len(r))[ok]
    xs = np.concatenate([[pose.x], pose.x + r[ok] * np.cos(a)])
    ys = np.concatenate([[pose.y], pose.y + r[ok] * np.sin(a)])
    lo[0], lo[1] = min(lo[0], xs.min()), min(lo[1], ys.min())
    hi[0], hi[1] = max(hi[0], xs.max()), max(hi[1], ys.max())
