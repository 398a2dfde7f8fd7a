"""The parts of a log that code acts on, checked once where they are read: the ``pafart``
metadata record (at open), each event, each scan's angles and limits and each pose. A log is
outside input: one bad value becomes one ``LogError`` naming the file and the key, never a
KeyError three modules later."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ..errors import LogError
from ..inputs import finite_number, is_box
from ..types import Pose2D, Scan

__all__ = ["beam_spacing_taken", "check_event", "check_metadata", "check_pose", "check_scan",
           "check_world", "scan_problem"]

_MAX_SPAN_M = 1e6  # a world wider than 1000 km is a unit error, not a building
_MAX_TRIALS = 1_000_000
_MAX_COORD_M = 1e8  # an obstacle further out than 100,000 km is no place on Earth
# A scan's beam angles: no driver starts a scan more than a few turns round, nor turns more
# than twice in one; beams closer than a microradian are one direction (the perception's
# sectors divide by the spacing). 0 is one direction for every beam, as a single-beam sensor.
_MAX_ANGLE = 8 * math.pi
_MAX_APERTURE = 4 * math.pi
MIN_BEAM_SPACING = 1e-6


def _numbers(value: Any, n: int) -> bool:
    return isinstance(value, list) and len(value) == n and all(finite_number(v) for v in value)


def _fail(path: Path, where: str, problem: str) -> LogError:
    return LogError(f"{path}: {where} {problem}")


def check_metadata(meta: dict[str, Any], path: Path) -> dict[str, Any]:
    """The metadata record, its acted-on keys checked (``world_bounds``, ``robot_radius``,
    ``laser``, ``ir``, ``frames``, ``trials``); other keys pass as they are."""
    where = "metadata"
    bounds = meta.get("world_bounds")
    if bounds is not None:
        if not _numbers(bounds, 4):
            raise _fail(path, f"{where} world_bounds", f"must be 4 finite numbers, got "
                        f"{str(bounds)[:60]}")
        x0, y0, x1, y1 = bounds
        if not (x0 < x1 and y0 < y1):
            raise _fail(path, f"{where} world_bounds", f"needs x0 < x1 and y0 < y1, got {bounds}")
        if max(x1 - x0, y1 - y0) > _MAX_SPAN_M:
            raise _fail(path, f"{where} world_bounds", f"spans more than {_MAX_SPAN_M:g} m")
    radius = meta.get("robot_radius")
    if radius is not None and not (finite_number(radius) and 0 < radius <= 100):
        raise _fail(path, f"{where} robot_radius", f"must be a number in (0, 100] m, got "
                    f"{str(radius)[:40]}")
    for sensor in ("laser", "ir"):
        spec = meta.get(sensor)
        if spec is None:
            continue
        if not isinstance(spec, dict):
            raise _fail(path, f"{where} {sensor}", f"must be a JSON object, got {str(spec)[:40]}")
        if "mount" in spec and not _numbers(spec["mount"], 3):
            raise _fail(path, f"{where} {sensor}.mount", "must be 3 finite numbers (x, y, yaw)")
        if "max_range" in spec and not (finite_number(spec["max_range"]) and spec["max_range"] > 0):
            raise _fail(path, f"{where} {sensor}.max_range", "must be a positive number")
    frames = meta.get("frames")
    if frames is not None and not (isinstance(frames, dict) and all(
            isinstance(v, str) and v for v in frames.values())):
        raise _fail(path, f"{where} frames", "must map map, odom, base and laser to frame names")
    trials = meta.get("trials")
    if trials is not None and not (isinstance(trials, list)
                                   and all(isinstance(t, dict) for t in trials)):
        raise _fail(path, f"{where} trials", "must be a list of JSON objects")
    return meta


def _trial(data: dict, path: Path, where: str) -> None:
    trial = data.get("trial")
    if not (isinstance(trial, int) and not isinstance(trial, bool)
            and 0 <= trial < _MAX_TRIALS):
        raise _fail(path, where, f"needs an integer 'trial' in [0, {_MAX_TRIALS}), got "
                    f"{str(trial)[:30]}")


def _obstacle(rect: Any) -> bool:
    return is_box(rect) and all(abs(v) <= _MAX_COORD_M for v in rect)


def check_world(added: dict[str, tuple], stamp_ns: int, path: Path) -> None:
    """A ground-truth world update's obstacles: boxes x0 < x1, y0 < y1 of finite coordinates
    within 10⁸ m (the metrics measure areas and distances against them)."""
    for oid, rect in added.items():
        if not _obstacle(rect):
            raise _fail(path, f"world update at t = {stamp_ns / 1e9:.3f} s:",
                        f"obstacle {oid[:40]!r} must be a box x0 < x1, y0 < y1 of finite "
                        f"coordinates within {_MAX_COORD_M:g} m, got {list(rect)}")


def check_event(kind: Any, data: Any, stamp_ns: int, path: Path) -> None:
    """An event's fields that code reads; unknown kinds pass."""
    where = f"event at t = {stamp_ns / 1e9:.3f} s"
    if not isinstance(kind, str) or not isinstance(data, dict):
        raise _fail(path, where, "is not a JSON object with a 'kind'")
    where = f"{kind} {where}"
    if kind in ("trial_start", "trial_end", "stuck"):
        _trial(data, path, where)
    if kind == "trial_start":
        if data.get("start") is not None and not _numbers(data["start"], 3):
            raise _fail(path, where, "'start' must be 3 finite numbers")
        goal = data.get("goal")
        if goal is not None and not is_box(goal):
            raise _fail(path, where, "'goal' must be a box x0, y0, x1, y1")
    elif kind == "trial_end":
        for key in ("t_start", "t_end", "path_length", "stuck_count", "real_aims",
                    "predictive_aims", "splits", "merges"):
            if data.get(key) is not None and not finite_number(data[key]):
                raise _fail(path, where, f"'{key}' must be a finite number")
        if data.get("success") is not None and not isinstance(data["success"], bool):
            raise _fail(path, where, "'success' must be true or false")
        if data.get("reason") is not None and not isinstance(data["reason"], str):
            raise _fail(path, where, "'reason' must be text")
    elif kind == "world_change":
        added, removed = data.get("added", {}), data.get("removed", [])
        if not (isinstance(added, dict) and all(_obstacle(v) for v in added.values())):
            raise _fail(path, where, "'added' must map ids to boxes x0 < x1, y0 < y1 of finite "
                        f"coordinates within {_MAX_COORD_M:g} m")
        if not (isinstance(removed, list) and all(isinstance(v, str) for v in removed)):
            raise _fail(path, where, "'removed' must be a list of obstacle ids")


def beam_spacing_taken(spacing: float) -> bool:
    """Whether beams ``spacing`` rad apart are ones code can use: all one direction (0), or
    at least MIN_BEAM_SPACING apart. The one rule for logs, imports and scenarios."""
    return spacing == 0 or abs(spacing) >= MIN_BEAM_SPACING


def scan_problem(scan: Scan) -> str | None:
    """What makes a scan's geometry one no code can use, or None: angles not finite, a
    nonzero spacing under a microradian (the perception's sectors divide by it), more than
    two turns of aperture, anything but 0 <= range_min <= range_max (which may be inf)."""
    start, spacing, n = scan.angle_min, scan.angle_increment, len(scan.ranges_m)
    if not (math.isfinite(start) and abs(start) <= _MAX_ANGLE):
        return f"angle_min must be finite and within ±{_MAX_ANGLE:.4g} rad, got {start:g}"
    if not (math.isfinite(spacing) and beam_spacing_taken(spacing)):
        return (f"angle_increment must be 0 or finite of at least {MIN_BEAM_SPACING:g} rad, got "
                f"{spacing:g}")
    if abs(spacing) * max(n - 1, 0) > _MAX_APERTURE:
        return f"its {n} beams of {spacing:g} rad turn more than twice"
    low, high = scan.range_min, scan.range_max
    if not (math.isfinite(low) and 0 <= low <= high):  # NaN fails too
        return f"needs 0 <= range_min <= range_max, got range_min {low:g}, range_max {high:g}"
    return None


def check_scan(scan: Scan, sensor: str, stamp_ns: int, path: Path) -> Scan:
    """``scan`` if it has no ``scan_problem``; ``sensor`` names it in the error ("laser",
    "IR", a bag's topic)."""
    problem = scan_problem(scan)
    if problem is not None:
        raise _fail(path, f"{sensor} scan at t = {stamp_ns / 1e9:.3f} s:", problem)
    return scan


def check_pose(pose: Pose2D, role: str, stamp_ns: int, path: Path) -> Pose2D:
    """``pose`` if x, y and heading are finite; ``role`` names it ("odom", "true")."""
    if not all(map(math.isfinite, pose)):
        raise _fail(path, f"{role} pose at t = {stamp_ns / 1e9:.3f} s", "is not finite: "
                    f"{tuple(pose)}")
    return pose
