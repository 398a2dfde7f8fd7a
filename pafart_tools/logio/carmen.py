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
    PARAM name value [host timestamp]      (robot_frontlaser_offset, robot_rearlaser_offset,
                                            robot_front_laser_max: the laser's maximum range)

The maximum range is ``max_range`` if given, else a PARAM's, else 80 m (the SICK of the Intel
log marks no return with 81.83). RLASER scans share the front laser's frame (their angles turned
by π), so they are kept only when both laser offsets are zero. The pose of a scan comes from its
own line (FLASER and ROBOTLASER1 carry the corrected laser
pose) or is interpolated from ODOM. Ranges at or beyond the maximum range become ``inf``.
Unknown message types, and lines that do not parse, are skipped and counted.
"""

from __future__ import annotations

import gzip
import heapq
import math
import re
import zlib
from array import array
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit

from ..errors import ConfigError, LogError
from ..inputs import regular_file
from ..types import Pose2D, Scan, StepBatch
from .validate import beam_spacing_taken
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
    malformed_lines: list[int] = field(default_factory=list)  # the first few, 1-based

    def reject(self, line: int) -> None:
        self.malformed += 1
        if len(self.malformed_lines) < 10:
            self.malformed_lines.append(line)


# What a field may hold (a line breaking one is skipped as malformed, its number kept): ROS
# time is int32 seconds; beyond these, coordinates and angles are garbage, not a robot.
_MAX_STAMP_S = 2**31 - 1
_MAX_COORD_M = 1e6
_MAX_ANGLE = 4 * math.pi
_MAX_HEADING = 1e3  # rad: dead reckoning may wind up, not without bound
_MAX_BEAMS = 100_000


def _stamp(text: str) -> int:
    return _stamp_value(float(text))


def _count(value: float, least: int = 0) -> int:
    if not (math.isfinite(value) and value == int(value) and least <= value <= _MAX_BEAMS):
        raise ValueError("count")
    return int(value)


def _pose(x: float, y: float, th: float) -> Pose2D:
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th) and
            abs(x) <= _MAX_COORD_M and abs(y) <= _MAX_COORD_M and abs(th) <= _MAX_HEADING):
        raise ValueError("pose")
    return Pose2D(float(x), float(y), float(th))


def _checked_ranges(ranges: np.ndarray) -> np.ndarray:
    """Ranges are numbers >= 0 (inf: no return); a word, NaN or a negative range is not."""
    if np.isnan(ranges).any() or (ranges < 0).any():
        raise ValueError("ranges")
    return ranges


_POW10 = np.array([10.0**k for k in range(23)])


@njit(cache=True)
def _scan_numbers(buf, values, exact, line_of):
    """Split ASCII ``buf`` at spaces and parse each token as a decimal number.

    Clinger's fast path: with at most 15 significant digits and a power of ten up to 10^22,
    digits·10^e (or digits/10^-e) is one correctly rounded operation, so the value equals
    Python's ``float(token)``. A token without digits is a word (NaN); every other token gets
    ``exact = False``, for the caller to parse with ``float``. Returns the token count.
    """
    n, i, size, line = 0, 0, buf.shape[0], 0
    while i < size:
        while i < size and (buf[i] == 32 or buf[i] == 9 or buf[i] == 10 or buf[i] == 13):
            if buf[i] == 10:
                line += 1
            i += 1
        if i >= size:
            break
        start = i
        while i < size and not (buf[i] == 32 or buf[i] == 9 or buf[i] == 10 or buf[i] == 13):
            i += 1
        j, sign = start, 1.0
        if buf[j] == 45 or buf[j] == 43:
            sign = -1.0 if buf[j] == 45 else 1.0
            j += 1
        mantissa, digits, scale, seen, good = 0, 0, 0, False, True
        dot = False
        while j < i and good:
            c = buf[j]
            if 48 <= c <= 57:
                seen = True
                if mantissa == 0 and c == 48:
                    if dot:
                        scale -= 1
                else:
                    mantissa = mantissa * 10 + (c - 48)
                    digits += 1
                    if dot:
                        scale -= 1
            elif c == 46 and not dot:
                dot = True
            elif (c == 101 or c == 69) and seen:
                j += 1
                esign, e = 1, 0
                if j < i and (buf[j] == 45 or buf[j] == 43):
                    esign = -1 if buf[j] == 45 else 1
                    j += 1
                if j >= i:
                    good = False
                while j < i and good:
                    if 48 <= buf[j] <= 57:
                        e = e * 10 + (buf[j] - 48)
                    else:
                        good = False
                    j += 1
                scale += esign * e
                break
            else:
                good = False
            j += 1
        if n < values.shape[0]:
            line_of[n] = line
            if not seen:  # a word (no digits): not a number
                values[n], exact[n] = np.nan, True
            elif not good:
                values[n], exact[n] = np.nan, False
            elif digits <= 15 and -22 <= scale <= 22:
                v = float(mantissa)
                values[n] = sign * (v * _POW10[scale] if scale >= 0 else v / _POW10[-scale])
                exact[n] = True
            else:
                values[n], exact[n] = np.nan, False
        n += 1
    return n


_SEPARATORS = re.compile(r"[ \t\r\n]+")


def _tokens(line: str) -> list[str]:
    """A line's tokens as ``_scan_numbers`` splits it: at spaces, tabs and line ends only.
    ``str.split`` also splits at control characters such as \\x1c and \\x0c, and its k-th
    token would then be another number than the scan's (or none)."""
    return [t for t in _SEPARATORS.split(line) if t]


def _numbers_many(lines: list[str]) -> list[np.ndarray]:
    """Every line's tokens as float64 (NaN for words), equal to ``float(token)``; one scan
    over the joined text, so the per-line cost is a slice."""
    text = "\n".join(lines)
    raw = np.frombuffer(text.encode("ascii", "replace"), dtype=np.uint8)
    size = raw.shape[0] // 2 + 1
    values, exact = np.empty(size), np.empty(size, dtype=np.bool_)
    line_of = np.empty(size, dtype=np.int64)
    n = _scan_numbers(raw, values, exact, line_of)
    values, exact, line_of = values[:n], exact[:n], line_of[:n]
    if not exact.all():
        for k in np.flatnonzero(~exact):
            first = int(np.searchsorted(line_of, line_of[k]))
            try:
                values[k] = float(_tokens(lines[line_of[k]])[k - first])
            except ValueError:
                values[k] = np.nan
    cuts = np.searchsorted(line_of, np.arange(1, len(lines)))
    return np.split(values, cuts)


def _parse_laser(kind: str, v: np.ndarray, max_range: float):
    """A FLASER/RLASER/ROBOTLASER1/RAWLASER line, from its tokens as numbers."""
    if kind in _OLD_LASERS:
        n = _count(v[1], least=1)
        if len(v) != n + 11:
            raise ValueError("field count")
        fov = math.pi
        start = -fov / 2 + (math.pi if kind == "RLASER" else 0.0)  # the rear laser looks back
        return CarmenScan(_stamp_value(v[8 + n]), _checked_ranges(v[2 : 2 + n].copy()), start,
                          fov / max(n - 1, 1), max_range, _pose(*v[2 + n : 5 + n]),
                          _OLD_LASERS[kind])
    start, fov, res, laser_max = (float(t) for t in v[2:6])
    if not all(math.isfinite(a) and abs(a) <= _MAX_ANGLE for a in (start, fov, res)) or \
            not (math.isfinite(laser_max) and 0 <= laser_max <= _MAX_COORD_M):
        raise ValueError("laser geometry")
    n = _count(v[8], least=1)
    ranges = _checked_ranges(v[9 : 9 + n].copy())
    if len(ranges) != n:
        raise ValueError("field count")
    m = _count(v[9 + n])
    rest = v[10 + n + m :]
    limit = min(laser_max, max_range) if laser_max > 0 else max_range
    increment = res if n < 2 else fov / (n - 1)
    if not beam_spacing_taken(increment):  # finite: fov and res are
        raise ValueError("laser geometry")
    if kind == "ROBOTLASER1":
        if len(rest) != 14:
            raise ValueError("field count")
        return CarmenScan(_stamp_value(rest[11]), ranges, start, increment, limit,
                          _pose(*rest[0:3]), "robotlaser1")
    if len(rest) != 3:
        raise ValueError("field count")
    return CarmenScan(_stamp_value(rest[0]), ranges, start, increment, limit, None, kind.lower())


def _stamp_value(value: float) -> int:
    if not (math.isfinite(value) and 0 <= value <= _MAX_STAMP_S):
        raise ValueError("timestamp")
    return round(value * 1e9)


def _parse_line(words: list[str], summary: CarmenSummary):
    """ODOM and PARAM lines; other message types are counted as skipped."""
    kind = words[0]
    if kind == "ODOM":
        if len(words) != 10:
            raise ValueError("field count")
        x, y, th = (float(v) for v in words[1:4])
        return ("odom", _stamp(words[7]), _pose(x, y, th))
    if kind == "PARAM":
        if len(words) < 3:
            raise ValueError("field count")
        summary.params[words[1]] = words[2]
        return None
    summary.skipped[kind] += 1
    return None


# Words that start CARMEN lines; a file whose beginning has none of them is not CARMEN text.
_CARMEN_WORDS = re.compile(rb"^(#|PARAM |ODOM |FLASER |RLASER |ROBOTLASER|RAWLASER|TRUEPOS |"
                           rb"NEFF |SYNC |SONAR |BUMPER |GPS|IMU )", re.M)
_SNIFF_BYTES = 256 * 1024


def _sniff(path: Path) -> bool:
    """Refuse early what is not CARMEN text: binary data, or a beginning with no CARMEN line
    (a 100 MB random file used to be read and split whole before it was refused). Returns
    whether the file is gzipped."""
    with open(path, "rb") as f:
        head = f.read(_SNIFF_BYTES)
    gz = head[:2] == b"\x1f\x8b"
    if gz:
        try:
            head = zlib.decompressobj(16 + zlib.MAX_WBITS).decompress(head, _SNIFF_BYTES)
        except zlib.error as exc:
            raise LogError(f"{path}: not a readable CARMEN log (gzip: {exc})") from None
    if b"\x00" in head or (head and not _CARMEN_WORDS.search(head)):
        raise LogError(f"{path}: not CARMEN text (no FLASER, ROBOTLASER1, RAWLASER, ODOM or "
                       f"PARAM line in its first {_SNIFF_BYTES >> 10} kB)")
    return gz


_BLOCK_LINES = 4096  # lines parsed together: the numba number scan runs per block
_REORDER = 1024  # scans held to put a log's out-of-order lines back in time order


def _line_blocks(path: Path) -> Iterator[tuple[int, list[str]]]:
    """(number of the first line, lines) in blocks, streamed: memory does not grow with the
    log (a gzipped log is decompressed as it is read)."""
    try:
        regular_file(path, LogError)
        gz = _sniff(path)
        with (gzip.open(path, "rb") if gz else open(path, "rb")) as f:
            first, block = 1, []
            for raw in f:
                block.append(raw.decode("utf-8", errors="replace").rstrip("\r\n"))
                if len(block) == _BLOCK_LINES:
                    yield first, block
                    first, block = first + len(block), []
            if block:
                yield first, block
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except (EOFError, gzip.BadGzipFile, zlib.error) as exc:
        raise LogError(f"{path}: not a readable CARMEN log ({exc})") from None


def parse_carmen(path: str | Path, max_range: float = DEFAULT_MAX_RANGE,
                 summary: CarmenSummary | None = None) -> Iterator[CarmenScan | tuple]:
    """Yield scans and ("odom", stamp_ns, pose) records in file order.

    The file is streamed.
    """
    path = Path(path)
    summary = summary if summary is not None else CarmenSummary()
    for first, block in _line_blocks(path):
        yield from _parse_block(first, block, max_range, summary)


def _parse_block(first: int, lines: list[str], max_range: float, summary: CarmenSummary
                 ) -> Iterator[CarmenScan | tuple]:
    numbered = range(first, first + len(lines))
    kinds = [line[: line.find(" ")] if " " in line else line.strip() for line in lines]
    lasers = [k in _OLD_LASERS or k == "ROBOTLASER1" or k.startswith("RAWLASER") for k in kinds]
    numbers = iter(_numbers_many([line for line, laser in zip(lines, lasers, strict=True)
                                  if laser]))
    for number, line, kind, laser in zip(numbered, lines, kinds, lasers, strict=True):
        if not kind or kind.startswith("#"):
            continue
        if laser:
            try:
                record = _parse_laser(kind, next(numbers), max_range)
            except (ValueError, IndexError, OverflowError):
                summary.reject(number)
                continue
            summary.scans += 1
            yield record
            continue
        try:
            record = _parse_line(line.split(), summary)
        except (ValueError, IndexError, OverflowError):
            summary.reject(number)
            continue
        if record is not None:
            summary.odometry += 1
            yield record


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


_MAX_RANGE_PARAMS = ("robot_front_laser_max", "laser_front_laser_max_range",
                     "laser_laser1_max_range")


def _param_number(path: Path, params: dict[str, str], name: str, limit: float = 10.0) -> float:
    """A PARAM the import acts on (a laser offset, m): a number within ``limit``, 0 if absent."""
    text = params.get(name) or "0"
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and abs(value) <= limit):
        raise LogError(f"{path}: PARAM {name} = {text[:30]!r} is not a number in "
                       f"[-{limit:g}, {limit:g}] m")
    return value


def _max_range_param(params: dict[str, str]) -> float | None:
    """The front laser's maximum range from the log's PARAM lines, if it has one."""
    for name in _MAX_RANGE_PARAMS:
        try:
            value = float(params[name])
        except (KeyError, ValueError):
            continue
        if math.isfinite(value) and 0 < value <= _MAX_COORD_M:
            return value
    return None


def import_carmen(path: str | Path, output: str | Path, max_range: float | None = None,
                  margin: float = 1.0, progress: Callable[[float], None] | None = None
                  ) -> CarmenSummary:
    """Convert a CARMEN log to ``output``; ``progress(fraction)`` follows the writing.

    The file is streamed three times, so that memory does not grow with its scans: the PARAM
    and ODOM lines first (RAWLASER poses need the ODOM lines that follow them), then the scans
    for the world bounds (the log's metadata, written first), then the scans to write. Only
    the odometry track is kept whole (32 bytes per ODOM line). Scans are written in time
    order, through a reorder buffer of ``_REORDER`` scans.
    """
    path = Path(path)
    if max_range is not None and not (math.isfinite(max_range) and 0 < max_range <= _MAX_COORD_M):
        raise ConfigError(f"--max-range must lie in (0, {_MAX_COORD_M:g}] m, got {max_range}")
    summary = CarmenSummary()
    track_stamps, track_poses = array("q"), array("d")  # 32 bytes per ODOM line
    for record in parse_carmen(path, math.inf, summary):
        if not isinstance(record, CarmenScan):
            track_stamps.append(record[1])
            track_poses.extend(record[2])
    if max_range is None:  # the PARAM lines are known only now
        max_range = _max_range_param(summary.params) or DEFAULT_MAX_RANGE
    if not summary.scans:
        raise LogError(f"{path}: no laser lines (FLASER, RLASER, ROBOTLASER1, RAWLASER) found"
                       f" ({summary.malformed} malformed line(s))")
    stamps = np.frombuffer(track_stamps, dtype=np.int64)
    order = np.argsort(stamps, kind="stable")
    stamps, poses = stamps[order], np.frombuffer(track_poses).reshape(-1, 3)[order]
    offset = _param_number(path, summary.params, "robot_frontlaser_offset")
    rear = _param_number(path, summary.params, "robot_rearlaser_offset")
    front = Pose2D(offset, 0.0, 0.0)

    def placed_scans(count_skipped: bool) -> Iterator[tuple[CarmenScan, Pose2D]]:
        """Scans with their robot pose, in time order: real logs have a few lines out of
        order, so scans pass through a bounded reorder buffer; one later than that is
        skipped (and counted)."""
        buffer: list[tuple[int, int, CarmenScan, Pose2D]] = []
        last = -1
        for k, (record, robot) in enumerate(posed(count_skipped)):
            heapq.heappush(buffer, (record.stamp_ns, k, record, robot))
            while len(buffer) > _REORDER:
                stamp, _, scan, pose = heapq.heappop(buffer)
                if stamp < last:
                    if count_skipped:
                        summary.skipped["scan out of time order"] += 1
                    continue
                last = stamp
                yield scan, pose
        for stamp, _, scan, pose in sorted(buffer):
            if stamp >= last:
                yield scan, pose
            elif count_skipped:
                summary.skipped["scan out of time order"] += 1

    def runs(count_skipped: bool) -> Iterator[list[tuple[CarmenScan, Pose2D]]]:
        """Placed scans in time order, in runs of one shape (at most _REORDER each)."""
        run: list[tuple[CarmenScan, Pose2D]] = []
        for record, robot in placed_scans(count_skipped):
            if run and (_shape(run[0][0]) != _shape(record) or len(run) == _REORDER):
                yield run
                run = []
            run.append((record, robot))
        if run:
            yield run

    def posed(count_skipped: bool) -> Iterator[tuple[CarmenScan, Pose2D]]:
        for record in parse_carmen(path, math.inf, CarmenSummary()):
            if not isinstance(record, CarmenScan):
                continue
            if record.sensor == "rear" and (offset != 0.0 or rear != 0.0):
                # one laser frame per log: a rear scan fits it only when both lasers sit at
                # the robot's centre
                if count_skipped:
                    summary.skipped["RLASER (laser offsets not zero)"] += 1
                continue
            if record.laser_pose is not None:
                lp = record.laser_pose
                c, s = math.cos(lp.theta), math.sin(lp.theta)
                robot = Pose2D(lp.x - c * offset, lp.y - s * offset, lp.theta)
            else:
                robot = _interpolate(stamps, poses, record.stamp_ns)
                if robot is None:
                    continue
            yield record, robot

    lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
    placed, first_stamp = 0, None
    for run in runs(count_skipped=True):
        _, angle_min, increment, own_limit = _shape(run[0][0])
        limit = min(own_limit, max_range)
        ranges = np.array([r.ranges for r, _ in run])
        robots = np.array([tuple(p) for _, p in run])
        laser = robots + np.stack([offset * np.cos(robots[:, 2]), offset * np.sin(robots[:, 2]),
                                   np.zeros(len(robots))], 1)
        ok = np.isfinite(ranges) & (ranges < limit)
        a = laser[:, 2:3] + angle_min + increment * np.arange(ranges.shape[1])
        xs = np.where(ok, laser[:, :1] + ranges * np.cos(a), laser[:, :1])
        ys = np.where(ok, laser[:, 1:2] + ranges * np.sin(a), laser[:, 1:2])
        lo[:] = np.minimum(lo, [xs.min(), ys.min()])
        hi[:] = np.maximum(hi, [xs.max(), ys.max()])
        placed += len(run)
        first_stamp = run[0][0].stamp_ns if first_stamp is None else first_stamp
    if not placed:
        raise LogError(f"{path}: no scan has a pose (no FLASER/ROBOTLASER1 pose, no ODOM)")
    bounds = [float(lo[0] - margin), float(lo[1] - margin), float(hi[0] + margin),
              float(hi[1] + margin)]
    meta = {"source": "carmen", "source_file": path.name, "world_bounds": bounds,
            "laser": {"mount": [offset, 0.0, 0.0], "max_range": max_range, "frame_id": "laser"},
            "carmen_params": summary.params}
    written = 0
    with LogWriter(output, meta, laser_mount=front, engine="sdk") as log:
        log.write_static_tf(first_stamp, map_to_odom=True)
        for run in runs(count_skipped=False):
            first = run[0][0]
            limit = min(first.max_range, max_range)
            ranges = np.array([r.ranges for r, _ in run])
            log.write_batch(StepBatch(
                np.array([r.stamp_ns for r, _ in run], dtype=np.int64), None,
                np.array([tuple(p) for _, p in run]),
                np.where(ranges >= limit, np.inf, ranges), np.empty((len(run), 0)),
                Scan(0, np.empty(0), first.angle_min, first.angle_increment, 0.0, limit,
                     "laser"), None))
            written += len(run)
            if progress is not None:
                progress(written / placed)
    return summary


def _shape(scan: CarmenScan) -> tuple:
    """What scans must share to be written as one batch."""
    return len(scan.ranges), scan.angle_min, scan.angle_increment, scan.max_range
