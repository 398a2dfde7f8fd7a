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
  triangle A with the beams inside it.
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

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from .geometry import largest_inner_subrect, laser_triangle, rect_inside_triangle, rect_slice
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
    min_range: float = 0.0
    filter_isolated: bool = True
    filter_median: bool = True
    filter_distance: float = 0.10
    removal_margin: float = 0.05
    min_cut: float = 0.01
    sector_deg: float = 30.0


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
    """(n, 2) world points of the scan's valid returns (finite, within [min_range, max_range])."""
    ranges = scan.ranges_m
    dense = len(ranges) > 2 and abs(scan.angle_increment) <= _DENSE
    if params.filter_median and dense:
        ranges = median3(ranges, params.filter_distance)
    limit = scan.range_max if max_range is None else min(max_range, scan.range_max)
    valid = np.isfinite(ranges) & (ranges >= max(params.min_range, scan.range_min)) & \
        (ranges <= limit)
    angles = sensor.theta + scan.angles_rad
    xs = sensor.x + np.where(valid, ranges, 0.0) * np.cos(angles)
    ys = sensor.y + np.where(valid, ranges, 0.0) * np.sin(angles)
    if params.filter_isolated and dense:
        near = np.zeros(len(ranges), dtype=bool)
        # Neighbours on one surface lie r·Δθ/sin(incidence) apart: allow down to ~10° incidence.
        reach = np.maximum(params.filter_distance,
                           _GRAZING * np.where(valid, ranges, 0.0) * abs(scan.angle_increment))
        gap = np.hypot(np.diff(xs), np.diff(ys)) <= np.maximum(reach[1:], reach[:-1])
        both = valid[1:] & valid[:-1] & gap
        near[1:] |= both
        near[:-1] |= both
        valid &= near
    return np.stack([xs[valid], ys[valid]], axis=1)


def median3(ranges: np.ndarray, jump: float) -> np.ndarray:
    """Each range replaced by the median of itself and its two neighbours, where all three are
    returns within ``jump`` of each other (a surface); edges and no-returns stay as they are."""
    r = np.asarray(ranges, dtype=np.float64)
    out = r.copy()
    a, b, c = r[:-2], r[1:-1], r[2:]
    with np.errstate(invalid="ignore"):
        spread = np.maximum(np.maximum(a, b), c) - np.minimum(np.minimum(a, b), c)
    ok = np.isfinite(a) & np.isfinite(b) & np.isfinite(c) & (spread <= jump)
    mid = np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))
    out[1:-1] = np.where(ok, mid, b)
    return out


def sector_beams(n_beams: int, angle_increment: float, sector_deg: float) -> list[tuple[int, int]]:
    """Split a scan into consecutive beam ranges [k0, k1] of at most ``sector_deg`` each."""
    if n_beams < 2 or angle_increment <= 0:
        return []
    aperture = angle_increment * (n_beams - 1)
    count = max(1, math.ceil(aperture / math.radians(sector_deg) - 1e-9))
    edges = np.linspace(0, n_beams - 1, count + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]


@njit(cache=True)
def slice_is_free(ox, oy, heading, x0, y0, x1, y1, angles, ranges, k0, k1, half_step, margin):
    """True when beams k0..k1 reach the rectangle's slice Γ and none returns inside it."""
    lo, hi, radius = rect_slice(ox, oy, heading, x0, y0, x1, y1)
    reached = False
    for k in range(k0, k1 + 1):
        if angles[k] + half_step < lo or angles[k] - half_step > hi:
            continue
        reached = True
        if ranges[k] <= radius + margin:  # a return in Γ: the object, or one occluding it
            return False
    return reached


@njit(cache=True)
def _analyse(rects, tri, ox, oy, heading, angles, ranges, k0, k1, half_step, margin, min_cut,
             actions, out):
    bx0, by0 = tri[:, 0].min(), tri[:, 1].min()
    bx1, by1 = tri[:, 0].max(), tri[:, 1].max()
    for j in range(rects.shape[0]):
        x0, y0, x1, y1 = rects[j, 0], rects[j, 1], rects[j, 2], rects[j, 3]
        actions[j] = 0
        if x1 < bx0 or x0 > bx1 or y1 < by0 or y0 > by1:
            continue
        if rect_inside_triangle(tri, x0, y0, x1, y1):
            if slice_is_free(ox, oy, heading, x0, y0, x1, y1, angles, ranges, k0, k1,
                             half_step, margin):
                actions[j] = 1
            continue
        px0, py0, px1, py1, axis = largest_inner_subrect(tri, x0, y0, x1, y1)
        if axis < 0:
            continue
        cut = px1 - px0 if axis == 0 else py1 - py0
        if cut < min_cut:
            continue
        if not slice_is_free(ox, oy, heading, px0, py0, px1, py1, angles, ranges, k0, k1,
                             half_step, margin):
            continue
        lo, hi = (x0, x1) if axis == 0 else (y0, y1)
        clo, chi = (px0, px1) if axis == 0 else (py0, py1)
        if clo <= lo and chi >= hi:
            continue
        # Remainders thinner than min_cut are dropped: a sliver outside A is not worth a FAR.
        has_low, has_high = clo - lo >= min_cut, hi - chi >= min_cut
        if not (has_low or has_high):
            actions[j] = 1
            continue
        n = 0
        for keep, a, b in ((has_low, lo, clo), (has_high, chi, hi)):
            if keep:
                if axis == 0:
                    out[j, n, 0], out[j, n, 1], out[j, n, 2], out[j, n, 3] = a, y0, b, y1
                else:
                    out[j, n, 0], out[j, n, 1], out[j, n, 2], out[j, n, 3] = x0, a, x1, b
                n += 1
        actions[j] = 2 if n == 1 else 3


def removal_decisions(rects: np.ndarray, scan: Scan, sensor: Pose2D,
                      params: PerceptionParams, k0: int, k1: int) -> list[RemovalDecision]:
    """Section V for one sector (beams k0..k1) of a laser scan against world FARs (N, 4)."""
    rects = np.ascontiguousarray(rects, dtype=np.float64).reshape(-1, 4)
    if len(rects) == 0:
        return []
    angles = scan.angles_rad
    # Returns closer than min_range are unreliable, not free space: they count as occluders.
    ranges = np.where(scan.ranges_m < params.min_range, 0.0, scan.ranges_m)
    ranges = np.where(np.isnan(ranges), 0.0, ranges)
    tri = laser_triangle((sensor.x, sensor.y), sensor.theta, angles[k0], angles[k1],
                         scan.range_max)
    actions = np.zeros(len(rects), dtype=np.int64)
    out = np.zeros((len(rects), 2, 4))
    _analyse(rects, tri, sensor.x, sensor.y, sensor.theta, angles, ranges, k0, k1,
             abs(scan.angle_increment) / 2, params.removal_margin, params.min_cut, actions, out)
    decisions = []
    for j in np.flatnonzero(actions):
        action = int(actions[j])
        keep = tuple(out[j, 0]) if action >= SHRINK else None
        new = tuple(out[j, 1]) if action == SPLIT else None
        decisions.append(RemovalDecision(int(j), action, keep, new))
    return decisions
