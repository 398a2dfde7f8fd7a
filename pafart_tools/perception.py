"""From range readings to map evidence (Section V): world points, and the removal of FARs.

Two jobs, both per scan:

* ``scan_points``: range readings → world points of occupied space, with the paper's "sensor
  data filtering": ranges on a surface are median-filtered over three beams, and an isolated
  return, with no angular neighbour's point closer than ``filter_distance`` (or than the
  spacing of a surface seen at 10° incidence, whichever is larger), is rejected as noise
  (sparse scans such as an IR ring pass unfiltered).
* ``removal_decisions``: which FARs the laser now shows to be free, by the complete FAR analysis
  (the FAR lies in the perceptual range A and no laser point falls in its slice Γ → prune, CP)
  and the partial analysis (only P0, the largest sub-rectangle inside A, is free → shrink with
  CDU, Fig. 5(a), or split with CDU + CDC, Fig. 5(b)).

Choices the paper leaves open, kept as parameters (``PerceptionParams``):

* A wide laser is cut into sectors of at most ``sector_deg`` (the paper's 30°), each its own
  triangle A with the beams inside it; A reaches ``perceptual_range`` (default 8 m) or the
  laser's maximum range, whichever is shorter, so the no-returns of a long-range laser (80 m
  for the SICK of the Intel log) do not clear the map tens of metres away.
* Γ's radius is the FAR's farthest corner plus ``removal_margin``, so that the noisy returns of
  the object the FAR stands for still fall inside Γ.
* P0 is analysed only when at least ``min_cut`` wide, and a remainder thinner than ``min_cut``
  is dropped with P0 (if nothing remains, the FAR is pruned).
* A beam counts for Γ when its footprint (± half the beam spacing) overlaps Γ's angles; a FAR
  that no beam reaches keeps its evidence (nothing was seen, nothing is removed).
* A nearer return in Γ keeps the FAR (it may be occluded: no contrary evidence); a no-return beam
  is free space up to the maximum range.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numba import njit

from .geometry import (
    boxes_within,
    largest_inner_subrect,
    laser_triangle,
    ray_box_entry,
    rect_inside_triangle,
    rect_slice,
)
from .types import Pose2D, Scan

__all__ = [
    "KEEP",
    "PRUNE",
    "SHRINK",
    "SPLIT",
    "PerceptionParams",
    "RemovalDecision",
    "removal_decisions",
    "scan_points",
    "sector_beams",
    "sensor_pose",
    "slice_is_free",
]

KEEP, PRUNE, SHRINK, SPLIT = 0, 1, 2, 3

# Isolated-return filtering needs angular neighbours: scans sparser than 2° per beam (an IR ring)
# pass unfiltered.
_DENSE = math.radians(2.0)
_GRAZING = 1.0 / math.sin(math.radians(10.0))


@dataclass(frozen=True)
class PerceptionParams:
    min_range: float = 0.0  # m: nearer returns are unreliable (dropped, and never free space)
    filter_isolated: bool = True  # reject returns with no neighbour on the same surface
    filter_median: bool = True  # median of three beams on a surface
    filter_distance: float = 0.10  # m: neighbours no farther apart than this are on one surface
    removal_margin: float = 0.05  # m added to Γ's radius
    min_cut: float = 0.01  # m: the thinnest P0 analysed and the thinnest remainder kept
    sector_deg: float = 30.0  # widest triangle A
    perceptual_range: float = 8.0  # m: the farthest A reaches


class RemovalDecision(NamedTuple):
    """What the laser says about FAR ``index``: PRUNE, or SHRINK to ``keep`` (and SPLIT off
    ``new``), world rectangles (x0, y0, x1, y1)."""

    index: int
    action: int
    keep: tuple[float, float, float, float] | None
    new: tuple[float, float, float, float] | None


def sensor_pose(robot: Pose2D, mount: Pose2D) -> Pose2D:
    """The sensor's world pose from the robot's pose and the sensor's mount in base_link."""
    c, s = math.cos(robot.theta), math.sin(robot.theta)
    return Pose2D(robot.x + c * mount.x - s * mount.y, robot.y + s * mount.x + c * mount.y,
                  robot.theta + mount.theta)


def scan_points(scan: Scan, sensor: Pose2D, params: PerceptionParams,
                max_range: float | None = None) -> np.ndarray:
    """(n, 2) world points of the scan's valid returns (finite, within [min_range, max_range]),
    in counter-clockwise beam order whatever the scan's."""
    return _scan_points(*_points_args(scan, sensor, params, max_range))


def scan_points_unit(scan: Scan, sensor: Pose2D, params: PerceptionParams, origin: np.ndarray,
                     scale: float) -> tuple[np.ndarray, int]:
    """``scan_points`` mapped into FART space (``(p − origin)·scale``): the points inside
    [0, 1]^2 and how many fell outside."""
    return _scan_points_unit(*_points_args(scan, sensor, params, None), origin[0], origin[1],
                             scale)


def _points_args(scan: Scan, sensor: Pose2D, params: PerceptionParams,
                 max_range: float | None) -> tuple:
    scan = scan.counter_clockwise()
    limit = scan.range_max if max_range is None else min(max_range, scan.range_max)
    dense = len(scan.ranges_m) > 2 and abs(scan.angle_increment) <= _DENSE
    return (np.ascontiguousarray(scan.ranges_m, dtype=np.float64), scan.angle_min,
            scan.angle_increment, sensor.x, sensor.y, sensor.theta,
            max(params.min_range, scan.range_min), limit, params.filter_median and dense,
            params.filter_isolated and dense, params.filter_distance)


@njit(cache=True)
def _scan_points_unit(ranges, angle_min, increment, sx, sy, stheta, min_range, limit, median,
                      isolated, filter_distance, ox, oy, scale):
    """One call for the map learner's every scan (per-call costs were half of it)."""
    return _to_unit(_scan_points(ranges, angle_min, increment, sx, sy, stheta, min_range, limit,
                                 median, isolated, filter_distance), ox, oy, scale)


@njit(cache=True)
def _to_unit(points, ox, oy, scale):
    out = np.empty_like(points)
    n = 0
    for k in range(points.shape[0]):
        u, v = (points[k, 0] - ox) * scale, (points[k, 1] - oy) * scale
        if 0.0 <= u <= 1.0 and 0.0 <= v <= 1.0:
            out[n, 0], out[n, 1] = u, v
            n += 1
    return out[:n], points.shape[0] - n


@njit(cache=True)
def _scan_points(ranges, angle_min, increment, sx, sy, stheta, min_range, limit, median,
                 isolated, filter_distance):
    n = ranges.shape[0]
    r = ranges.copy()
    if median:
        for k in range(1, n - 1):
            a, b, c = ranges[k - 1], ranges[k], ranges[k + 1]
            if np.isfinite(a) and np.isfinite(b) and np.isfinite(c) and \
                    max(a, b, c) - min(a, b, c) <= filter_distance:
                r[k] = max(min(a, b), min(max(a, b), c))
    valid = np.empty(n, dtype=np.bool_)
    xs, ys = np.empty(n), np.empty(n)
    for k in range(n):
        valid[k] = np.isfinite(r[k]) and min_range <= r[k] <= limit
        angle = stheta + angle_min + increment * k
        xs[k] = sx + r[k] * np.cos(angle) if valid[k] else sx
        ys[k] = sy + r[k] * np.sin(angle) if valid[k] else sy
    keep = valid.copy()
    if isolated:
        for k in range(n):
            if not valid[k]:
                continue
            # Neighbours on one surface lie r·Δθ/sin(incidence) apart: allow ~10° incidence.
            reach = max(filter_distance, _GRAZING * r[k] * abs(increment))
            near = False
            for j in (k - 1, k + 1):
                if 0 <= j < n and valid[j]:
                    span = max(reach, _GRAZING * r[j] * abs(increment))
                    if np.hypot(xs[j] - xs[k], ys[j] - ys[k]) <= span:
                        near = True
            keep[k] = near
    count = 0
    for k in range(n):
        count += keep[k]
    out = np.empty((count, 2))
    i = 0
    for k in range(n):
        if keep[k]:
            out[i, 0], out[i, 1] = xs[k], ys[k]
            i += 1
    return out


@lru_cache(maxsize=64)
def _sector_array(n_beams: int, angle_increment: float, sector_deg: float) -> np.ndarray:
    return np.array(sector_beams(n_beams, angle_increment, sector_deg), dtype=np.int64)


@lru_cache(maxsize=64)
def sector_beams(n_beams: int, angle_increment: float, sector_deg: float) -> list[tuple[int, int]]:
    """Split a scan into consecutive beam ranges [k0, k1] of at most ``sector_deg`` each
    (either beam order: the ranges are of beam indices)."""
    if n_beams < 2 or angle_increment == 0:
        return []
    sectors = abs(angle_increment) * (n_beams - 1) / math.radians(sector_deg)
    whole = round(sectors)  # an aperture of k sectors up to rounding is k sectors, not k + 1
    # more sectors than beam pairs would repeat edges: a sector is at least one beam pair
    count = min(max(1, whole if math.isclose(sectors, whole) else math.ceil(sectors)),
                n_beams - 1)
    edges = np.linspace(0, n_beams - 1, count + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in itertools.pairwise(edges) if b > a]


@njit(cache=True)
def slice_is_free(ox, oy, heading, x0, y0, x1, y1, angles, ranges, k0, k1, half_step, margin):
    """True when beams k0..k1 reach the rectangle's slice Γ and none returns inside it.

    Angles are measured from the middle of the sector, so Γ never wraps around ±π.
    """
    mid = 0.5 * (angles[k0] + angles[k1])
    lo, hi, radius = rect_slice(ox, oy, heading + mid, x0, y0, x1, y1)
    lo, hi = lo + mid, hi + mid
    reached = False
    first, last = k0, k1
    if angles[k1] > angles[k0]:  # beams are evenly spaced: jump to those that can reach Γ
        step = (angles[k1] - angles[k0]) / (k1 - k0)
        first = max(k0, int(np.floor((lo - half_step - angles[k0]) / step)) + k0 - 1)
        last = min(k1, int(np.ceil((hi + half_step - angles[k0]) / step)) + k0 + 1)
    for k in range(first, last + 1):
        if angles[k] + half_step < lo or angles[k] - half_step > hi:
            continue
        reached = True
        if ranges[k] <= radius + margin:  # a return in Γ: the object, or one occluding it
            return False
    return reached


@njit(cache=True)
def _analyse(rects, sectors, ox, oy, heading, angles, directions, ranges, max_range, half_step,
             margin, min_cut, actions, out):
    """Each FAR takes the first decision a sector makes about it (prune, shrink or split).

    A FAR is tried only in the sectors its angular extent (bounded from its centre and
    half-diagonal) can reach; the exact tests decide.
    """
    actions[:] = KEEP
    n_sectors = sectors.shape[0]
    tris = np.empty((n_sectors, 3, 2))
    mids = np.empty(n_sectors)
    halves = np.empty(n_sectors)
    for s in range(n_sectors):
        k0, k1 = sectors[s, 0], sectors[s, 1]
        tris[s] = laser_triangle(ox, oy, heading, angles[k0], angles[k1], max_range)
        mids[s] = 0.5 * (angles[k0] + angles[k1])
        halves[s] = 0.5 * abs(angles[k1] - angles[k0]) + half_step
    # the wedge of directions a beam's footprint covers, widened past the angles' rounding;
    # its edges turned from the beams' own directions (no trigonometry per beam)
    c, s = np.cos(heading), np.sin(heading)
    wc, ws = np.cos(half_step + 1e-9), np.sin(half_step + 1e-9)
    edges = np.empty((2, 2))
    edges[0, 0], edges[0, 1] = c * wc + s * ws, s * wc - c * ws  # heading less the half wedge
    edges[1, 0], edges[1, 1] = c * wc - s * ws, s * wc + c * ws  # heading plus the half wedge
    for j in range(rects.shape[0]):
        x0, y0, x1, y1 = rects[j, 0], rects[j, 1], rects[j, 2], rects[j, 3]
        cx, cy = 0.5 * (x0 + x1) - ox, 0.5 * (y0 + y1) - oy
        dist = np.hypot(cx, cy)
        half_diag = 0.5 * np.hypot(x1 - x0, y1 - y0)
        if dist - half_diag > max_range:
            continue
        width = np.pi if dist <= half_diag else np.arcsin(half_diag / dist)
        centre = np.arctan2(cy, cx) - heading
        near = np.hypot(max(x0 - ox, 0.0, ox - x1), max(y0 - oy, 0.0, oy - y1))
        if not _footprint_passes(centre, width, near, margin, angles, ranges, half_step,
                                 ox, oy, directions, edges, x0, y0, x1, y1):
            continue
        for s in range(n_sectors):
            off = (centre - mids[s] + np.pi) % (2 * np.pi) - np.pi
            if abs(off) > halves[s] + width + 1e-9:
                continue
            # Necessary for any change: a beam of the FAR's footprint reaches past its near side
            # (Γ of the FAR or of any P0 in it starts no nearer).
            k0, k1 = sectors[s, 0], sectors[s, 1]
            first, last = k0, k1
            if angles[k1] > angles[k0]:
                step = (angles[k1] - angles[k0]) / (k1 - k0)
                base = mids[s] + off - angles[k0]
                first = max(k0, k0 + int(np.floor((base - width - half_step) / step)) - 1)
                last = min(k1, k0 + int(np.ceil((base + width + half_step) / step)) + 1)
            passes = False
            for k in range(first, last + 1):
                if ranges[k] > near + margin:
                    passes = True
                    break
            if not passes:
                continue
            _analyse_far(j, rects, tris[s], ox, oy, heading, angles, ranges, sectors[s, 0],
                         sectors[s, 1], half_step, margin, min_cut, actions, out)
            if actions[j] != KEEP:
                break


@njit(cache=True)
def _footprint_passes(centre, width, near, margin, angles, ranges, half_step, ox, oy,
                      directions, edges, x0, y0, x1, y1):
    """Whether a beam within ``width`` of the angle ``centre`` returns beyond the FAR's
    nearest point within its footprint, plus ``margin``: the fast "keep" for a FAR no beam
    sees past, which most FARs are.

    Why it is necessary for any change: a change needs a rectangle Q inside the FAR (the FAR,
    or P0) whose slice Γ a beam's footprint overlaps, with every such beam returning beyond
    Q's farthest corner plus the margin. A direction in Γ meets Q (a convex Q seen from
    outside), within half a beam spacing of that beam: so Q's farthest corner is no nearer
    than ``_footprint_near`` of the beam, and the beam returns beyond that plus the margin.
    """
    # Two beams at least, at increasing angles: a scan of one beam or of one angle has no
    # sector to analyse, and removal_decisions reads a scan counter-clockwise.
    n = angles.shape[0]
    step = (angles[n - 1] - angles[0]) / (n - 1)
    full = step * n >= 2 * np.pi - 1e-4  # angles are float32 in the log
    middle = 0.5 * (angles[0] + angles[n - 1])
    rel = (centre - middle + np.pi) % (2 * np.pi) - np.pi + middle - angles[0]
    if full:
        rel = rel % (2 * np.pi)
    lo = int(np.floor((rel - width - half_step) / step)) - 1
    hi = int(np.ceil((rel + width + half_step) / step)) + 1
    if full:
        windows = ((lo, min(hi, lo + n - 1)), (0, -1))
    else:
        # A partial aperture leaves a gap behind it, and a FAR across the gap lies at ``rel``
        # on one side of it and 2π away on the other: the beams of both sides are looked at.
        other = rel + 2 * np.pi if rel < middle - angles[0] else rel - 2 * np.pi
        windows = ((max(lo, 0), min(hi, n - 1)),
                   (max(int(np.floor((other - width - half_step) / step)) - 1, 0),
                    min(int(np.ceil((other + width + half_step) / step)) + 1, n - 1)))
    for first, last in windows:
        for k in range(first, last + 1):
            r = ranges[k % n]
            if r > near + margin:  # the FAR's nearest point bounds every beam's from below
                bound = _footprint_near(ox, oy, directions[k % n], edges, x0, y0, x1, y1, near)
                if r > bound + margin - 1e-9 * (1.0 + bound):
                    return True
    return False


@njit(cache=True)
def _footprint_near(ox, oy, beam, edges, x0, y0, x1, y1, near):
    """The distance from (ox, oy) to the nearest point of the box within a beam's footprint,
    the wedge of directions the beam's ± half a spacing, or inf if the wedge misses the box.
    Rounding can only make it smaller. ``beam``: the beam's (cos, sin) in the sensor frame;
    ``edges``: the sensor heading's less and plus the half wedge.

    The box's nearest point ``near`` away, if the wedge holds it (within a hair); else the
    nearest point of the box in the wedge lies on one of its two edges (the box and the wedge
    are convex, and the distance has no other minimum on the box): the nearer entry.
    """
    px, py = min(max(ox, x0), x1) - ox, min(max(oy, y0), y1) - oy
    if px == 0.0 and py == 0.0:
        return 0.0
    c, s = beam[0], beam[1]
    ax, ay = c * edges[0, 0] - s * edges[0, 1], s * edges[0, 0] + c * edges[0, 1]  # clockwise
    bx, by = c * edges[1, 0] - s * edges[1, 1], s * edges[1, 0] + c * edges[1, 1]
    hair = 1e-9 * near
    if ax * py - ay * px >= -hair and px * by - py * bx >= -hair:
        return near
    pad = 1e-9 * (1.0 + abs(x0) + abs(y0) + abs(x1) + abs(y1))
    return min(ray_box_entry(ox, oy, ax, ay, x0 - pad, y0 - pad, x1 + pad, y1 + pad),
               ray_box_entry(ox, oy, bx, by, x0 - pad, y0 - pad, x1 + pad, y1 + pad))


@lru_cache(maxsize=64)
def _beam_directions(n: int, angle_min: float, angle_increment: float) -> np.ndarray:
    """(n, 2) cos and sin of a scan geometry's beam angles, for ``_footprint_near``."""
    angles = angle_min + angle_increment * np.arange(n)
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    directions.flags.writeable = False
    return directions


@njit(cache=True)
def _analyse_far(j, rects, tri, ox, oy, heading, angles, ranges, k0, k1, half_step, margin,
                 min_cut, actions, out):
    x0, y0, x1, y1 = rects[j, 0], rects[j, 1], rects[j, 2], rects[j, 3]
    if rect_inside_triangle(tri, x0, y0, x1, y1):
        if slice_is_free(ox, oy, heading, x0, y0, x1, y1, angles, ranges, k0, k1,
                         half_step, margin):
            actions[j] = PRUNE
        return
    px0, py0, px1, py1, axis = largest_inner_subrect(tri, x0, y0, x1, y1)
    if axis < 0:
        return
    cut = px1 - px0 if axis == 0 else py1 - py0
    if cut < min_cut:
        return
    if not slice_is_free(ox, oy, heading, px0, py0, px1, py1, angles, ranges, k0, k1,
                         half_step, margin):
        return
    lo, hi = (x0, x1) if axis == 0 else (y0, y1)
    clo, chi = (px0, px1) if axis == 0 else (py0, py1)
    if clo <= lo and chi >= hi:
        return
    # Remainders thinner than min_cut are dropped: a sliver outside A is not worth a FAR.
    has_low, has_high = clo - lo >= min_cut, hi - chi >= min_cut
    if not (has_low or has_high):
        actions[j] = PRUNE
        return
    n = 0
    for keep, a, b in ((has_low, lo, clo), (has_high, chi, hi)):
        if keep:
            if axis == 0:
                out[j, n, 0], out[j, n, 1], out[j, n, 2], out[j, n, 3] = a, y0, b, y1
            else:
                out[j, n, 0], out[j, n, 1], out[j, n, 2], out[j, n, 3] = x0, a, x1, b
            n += 1
    actions[j] = SHRINK if n == 1 else SPLIT


def removal_decisions(rects: np.ndarray, scan: Scan, sensor: Pose2D,
                      params: PerceptionParams) -> list[RemovalDecision]:
    """Section V for a laser scan against world FARs (N, 4), every sector in one pass.

    Decisions are made against the FARs as given; a FAR two sectors would change takes the
    first sector's decision, and the next scan sees the result. A clockwise scan is read in
    counter-clockwise order (sectors, A and Γ are walked by increasing angle).
    """
    scan = scan.counter_clockwise()
    rects = np.ascontiguousarray(rects, dtype=np.float64).reshape(-1, 4)
    sectors = _sector_array(len(scan.ranges_m), scan.angle_increment, params.sector_deg)
    if len(rects) == 0 or not len(sectors):
        return []
    index, action, out = _decide(
        rects, sectors, sensor.x, sensor.y, sensor.theta, scan.angles_rad,
        _beam_directions(len(scan.ranges_m), scan.angle_min, scan.angle_increment),
        np.ascontiguousarray(scan.ranges_m, dtype=np.float64),
        max(params.min_range, scan.range_min), min(scan.range_max, params.perceptual_range),
        abs(scan.angle_increment) / 2, params.removal_margin, params.min_cut)
    return [RemovalDecision(j, a, tuple(box[0]) if a >= SHRINK else None,
                            tuple(box[1]) if a == SPLIT else None)
            for j, a, box in zip(index.tolist(), action.tolist(), out, strict=True)]


@njit(cache=True)
def _decide(rects, sectors, ox, oy, heading, angles, directions, ranges, min_range, max_range,
            half_step, margin, min_cut):
    """``removal_decisions``' work in one call (per-call costs were most of it): the FARs the
    changes concern, as (index, action, (keep, new)) arrays.

    Returns closer than ``min_range`` are unreliable, not free space: they count as occluders
    (as does a NaN). Only FARs with a point within ``max_range`` can change (A, the sectors'
    triangles, lies inside that disc): the others are left out before ``_analyse``, which then
    costs what the scan can reach, not the size of the map.
    """
    free = np.empty(ranges.shape[0])
    for k in range(ranges.shape[0]):
        free[k] = ranges[k] if ranges[k] >= min_range else 0.0
    near = boxes_within(ox, oy, rects, max_range)
    reach = np.empty((near.shape[0], 4))
    for i in range(near.shape[0]):
        reach[i] = rects[near[i]]
    actions = np.zeros(near.shape[0], dtype=np.int64)
    out = np.zeros((near.shape[0], 2, 4))
    _analyse(reach, sectors, ox, oy, heading, angles, directions, free, max_range, half_step,
             margin, min_cut, actions, out)
    count = 0
    for i in range(near.shape[0]):
        count += actions[i] != KEEP
    index = np.empty(count, dtype=np.int64)
    action = np.empty(count, dtype=np.int64)
    boxes = np.empty((count, 2, 4))
    n = 0
    for i in range(near.shape[0]):
        if actions[i] != KEEP:
            index[n], action[n], boxes[n] = near[i], actions[i], out[i]
            n += 1
    return index, action, boxes
