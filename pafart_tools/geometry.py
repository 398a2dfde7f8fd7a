"""Axis-aligned boxes and rays: the exact geometry that the simulator and perception share.

Boxes are arrays ``(..., 4)`` of ``x0, y0, x1, y1`` in metres; rays are origins and unit
directions ``(..., 2)``. Every function is vectorised over rays (and boxes) and exact up to
floating-point rounding: no sampling, no grids.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

__all__ = [
    "Scaling",
    "box_minus",
    "box_slot",
    "box_table_size",
    "boxes_within",
    "cast_rays",
    "disc_clearance",
    "largest_inner_subrect",
    "laser_triangle",
    "ray_box_distance",
    "ray_box_entry",
    "ray_exit_distance",
    "rect_inside_triangle",
    "rect_slice",
    "triangle_contains",
]


def _slab(origin: np.ndarray, direction: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Entry and exit parameters of rays through the slab lo <= o + t·d <= hi (one axis)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - origin) / direction
        t2 = (hi - origin) / direction
    parallel = direction == 0.0
    inside = (origin >= lo) & (origin <= hi)
    t_in = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    t_out = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    return t_in, t_out


def ray_box_distance(origins: np.ndarray, directions: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Distance along each ray to the first box it meets (0 from inside a box, inf for none).

    origins, directions: (..., 2); boxes: (k, 4). Returns (...).
    """
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    shape = np.shape(origins)[:-1]
    if len(boxes) == 0:
        return np.full(shape, np.inf)
    o = np.asarray(origins, dtype=np.float64)[..., None, :]
    d = np.asarray(directions, dtype=np.float64)[..., None, :]
    tx_in, tx_out = _slab(o[..., 0], d[..., 0], boxes[:, 0], boxes[:, 2])
    ty_in, ty_out = _slab(o[..., 1], d[..., 1], boxes[:, 1], boxes[:, 3])
    t_in = np.maximum(tx_in, ty_in)
    t_out = np.minimum(tx_out, ty_out)
    hit = (t_in <= t_out) & (t_out >= 0.0)
    return np.where(hit, np.maximum(t_in, 0.0), np.inf).min(axis=-1)


def ray_exit_distance(origins: np.ndarray, directions: np.ndarray, bounds) -> np.ndarray:
    """Distance along each ray, from inside ``bounds``, to the boundary wall."""
    x0, y0, x1, y1 = (float(v) for v in bounds)
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(d[..., 0] > 0, (x1 - o[..., 0]) / d[..., 0],
                      np.where(d[..., 0] < 0, (x0 - o[..., 0]) / d[..., 0], np.inf))
        ty = np.where(d[..., 1] > 0, (y1 - o[..., 1]) / d[..., 1],
                      np.where(d[..., 1] < 0, (y0 - o[..., 1]) / d[..., 1], np.inf))
    return np.maximum(np.minimum(tx, ty), 0.0)


@njit(cache=True)
def ray_box_entry(ox, oy, dx, dy, x0, y0, x1, y1):
    """Slab test: the distance along the ray (ox, oy) + t·(dx, dy) to the closed box, 0 from
    inside it, inf when the ray misses it."""
    if dx != 0.0:
        t1, t2 = (x0 - ox) / dx, (x1 - ox) / dx
        tin, tout = min(t1, t2), max(t1, t2)
    elif x0 <= ox <= x1:
        tin, tout = -np.inf, np.inf
    else:
        return np.inf
    if dy != 0.0:
        t1, t2 = (y0 - oy) / dy, (y1 - oy) / dy
        tin, tout = max(tin, min(t1, t2)), min(tout, max(t1, t2))
    elif not y0 <= oy <= y1:
        return np.inf
    if tin <= tout and tout >= 0.0:
        return max(tin, 0.0)
    return np.inf


@njit(cache=True)
def _cast_kernel(origins, angles, boxes, bounds, max_range, out):
    """Slab test per beam and box, then the boundary exit; the same arithmetic as above."""
    x0, y0, x1, y1 = bounds[0], bounds[1], bounds[2], bounds[3]
    for i in range(angles.shape[0]):
        ox, oy = origins[i, 0], origins[i, 1]
        for b in range(angles.shape[1]):
            dx, dy = np.cos(angles[i, b]), np.sin(angles[i, b])
            tx = (x1 - ox) / dx if dx > 0 else ((x0 - ox) / dx if dx < 0 else np.inf)
            ty = (y1 - oy) / dy if dy > 0 else ((y0 - oy) / dy if dy < 0 else np.inf)
            best = max(min(tx, ty), 0.0)
            for k in range(boxes.shape[0]):
                best = min(best, ray_box_entry(ox, oy, dx, dy, boxes[k, 0], boxes[k, 1],
                                               boxes[k, 2], boxes[k, 3]))
            out[i, b] = best if best <= max_range else np.inf


def cast_rays(
    origins: np.ndarray,
    angles: np.ndarray,
    boxes: np.ndarray,
    bounds,
    max_range: float,
) -> np.ndarray:
    """Range of each beam to the first box or boundary wall; ``inf`` beyond ``max_range``.

    origins: (n, 2) sensor positions; angles: (n, beams) world beam angles. Returns (n, beams).
    """
    angles = np.ascontiguousarray(np.atleast_2d(angles), dtype=np.float64)
    origins = np.ascontiguousarray(np.broadcast_to(origins, (angles.shape[0], 2)),
                                   dtype=np.float64)
    out = np.empty(angles.shape)
    _cast_kernel(origins, angles, np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 4),
                 np.asarray(bounds, dtype=np.float64), float(max_range), out)
    return out


def disc_clearance(position, heading: float, radius: float, boxes: np.ndarray, bounds) -> float:
    """How far a disc of ``radius`` at ``position`` can move along ``heading`` before touching.

    Exact: a box grown by a disc is the union of two grown boxes and four corner circles.
    """
    boxes = np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 4)
    x0, y0, x1, y1 = (float(v) for v in bounds)
    return float(_disc_clearance(float(position[0]), float(position[1]), float(heading),
                                 float(radius), boxes, x0, y0, x1, y1))


@njit(cache=True)
def _disc_clearance(px, py, heading, radius, boxes, x0, y0, x1, y1):
    """``disc_clearance`` in one call (it was some forty array operations, a third of the
    simulator's time). The corner circles' b = (c − p)·d is fused-multiply-added, as numpy's
    matrix product computed it before: the robot moves as it did, to the last bit."""
    dx, dy = np.cos(heading), np.sin(heading)
    lo_x, lo_y, hi_x, hi_y = x0 + radius, y0 + radius, x1 - radius, y1 - radius
    tx = (hi_x - px) / dx if dx > 0 else ((lo_x - px) / dx if dx < 0 else np.inf)
    ty = (hi_y - py) / dy if dy > 0 else ((lo_y - py) / dy if dy < 0 else np.inf)
    best = max(min(tx, ty), 0.0)
    r = radius
    for k in range(boxes.shape[0]):
        a0, a1, a2, a3 = boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3]
        best = min(best, ray_box_entry(px, py, dx, dy, a0 - r, a1, a2 + r, a3))
        best = min(best, ray_box_entry(px, py, dx, dy, a0, a1 - r, a2, a3 + r))
        for cx, cy in ((a0, a1), (a0, a3), (a2, a1), (a2, a3)):
            rx, ry = cx - px, cy - py
            b = _fma(rx, dx, ry * dy)
            c = (rx * rx + ry * ry) - r * r
            disc = b * b - c
            if disc >= 0.0 and (b >= 0.0 or c <= 0.0):
                best = min(best, 0.0 if c <= 0.0 else max(b - np.sqrt(disc), 0.0))
    return best


@intrinsic
def _fma(typingctx, x, y, z):
    """x·y + z rounded once (LLVM's fma: the same on every machine, in hardware or not)."""
    def codegen(context, builder, signature, args):
        double = ir.DoubleType()
        fma = builder.module.declare_intrinsic("llvm.fma", [double],
                                               ir.FunctionType(double, [double] * 3))
        return builder.call(fma, args)

    return types.float64(types.float64, types.float64, types.float64), codegen


# ---- the laser's perceptual range A and the slice Γ (Section V) ------------------------------


class Scaling:
    """World metres <-> FART space [0, 1]^2: one scale for both axes, so sizes keep their meaning.

    The unit square covers the world bounds grown by ``margin`` on every side, centred.
    """

    def __init__(self, bounds, margin: float = 0.5) -> None:
        x0, y0, x1, y1 = (float(v) for v in bounds)
        span = max(x1 - x0, y1 - y0) + 2 * margin
        self.bounds = (x0, y0, x1, y1)
        self.margin = float(margin)
        self.scale = 1.0 / span
        self.origin = np.array([(x0 + x1 - span) / 2, (y0 + y1 - span) / 2])

    def to_unit(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, dtype=np.float64) - self.origin) * self.scale

    def to_world(self, points: np.ndarray) -> np.ndarray:
        return np.asarray(points, dtype=np.float64) / self.scale + self.origin

    def rects_to_world(self, rects: np.ndarray) -> np.ndarray:
        """(N, 2, 2) FART rectangles (lower, upper corners) -> (N, 4) world x0, y0, x1, y1."""
        rects = np.asarray(rects, dtype=np.float64)
        return self.to_world(rects.reshape(-1, 2)).reshape(-1, 4)

    def rect_to_unit(self, rect) -> tuple[np.ndarray, np.ndarray]:
        lo = np.clip(self.to_unit(np.asarray(rect[:2])), 0.0, 1.0)
        hi = np.clip(self.to_unit(np.asarray(rect[2:])), 0.0, 1.0)
        return lo, np.maximum(hi, lo)

    def size_to_unit(self, metres: float) -> float:
        return metres * self.scale


@njit(cache=True)
def laser_triangle(ox, oy, heading, angle_lo, angle_hi, max_range):
    """A: (3, 2) vertices — the sensor, and the extreme beams' points at maximum range."""
    tri = np.empty((3, 2))
    tri[0, 0], tri[0, 1] = ox, oy
    tri[1, 0] = ox + max_range * np.cos(heading + angle_lo)
    tri[1, 1] = oy + max_range * np.sin(heading + angle_lo)
    tri[2, 0] = ox + max_range * np.cos(heading + angle_hi)
    tri[2, 1] = oy + max_range * np.sin(heading + angle_hi)
    return tri


_EDGE_EPS = 1e-12


@njit(cache=True)
def triangle_contains(tri, px, py):
    """Point in the closed triangle (either orientation), with a 1e-12 m tolerance."""
    sign = 0.0
    for k in range(3):
        ax, ay = tri[k, 0], tri[k, 1]
        bx, by = tri[(k + 1) % 3, 0], tri[(k + 1) % 3, 1]
        cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
        length = np.hypot(bx - ax, by - ay)
        d = cross / length if length > 0 else 0.0
        if abs(d) <= _EDGE_EPS:
            continue
        if sign == 0.0:
            sign = d
        elif sign * d < 0:
            return False
    return True


@njit(cache=True)
def rect_inside_triangle(tri, x0, y0, x1, y1):
    """A is convex, so a rectangle lies in A when its four corners do."""
    return (triangle_contains(tri, x0, y0) and triangle_contains(tri, x1, y0)
            and triangle_contains(tri, x1, y1) and triangle_contains(tri, x0, y1))


@njit(cache=True)
def _line_interval(tri, c, axis):
    """Interval of the other coordinate where the line (axis coordinate = c) meets A."""
    lo, hi = np.inf, -np.inf
    other = 1 - axis
    for k in range(3):
        a0, a1 = tri[k, axis], tri[k, other]
        b0, b1 = tri[(k + 1) % 3, axis], tri[(k + 1) % 3, other]
        if (a0 - c) * (b0 - c) > 0:
            continue
        if a0 == b0:
            lo, hi = min(lo, a1, b1), max(hi, a1, b1)
        else:
            v = a1 + (c - a0) * (b1 - a1) / (b0 - a0)
            lo, hi = min(lo, v), max(hi, v)
    return lo, hi


@njit(cache=True)
def largest_inner_subrect(tri, x0, y0, x1, y1):
    """P0: the biggest sub-rectangle of the FAR inside A cut by lines parallel to one side.

    Returns (px0, py0, px1, py1, axis): axis 0 when P0 keeps the FAR's full height and cuts it
    in x, 1 when it keeps the full width and cuts in y, −1 when no such P0 exists. A full-height
    strip lies in the convex A exactly when its top and bottom edges do, so each candidate is an
    intersection of two line-triangle intervals with the FAR's own extent.
    """
    best = (0.0, 0.0, 0.0, 0.0, -1)
    best_score = (-1.0, -1.0)
    for axis in range(2):
        if axis == 0:
            lo_a, hi_a = _line_interval(tri, y0, 1)
            lo_b, hi_b = _line_interval(tri, y1, 1)
            lo, hi = max(lo_a, lo_b, x0), min(hi_a, hi_b, x1)
            other = y1 - y0
        else:
            lo_a, hi_a = _line_interval(tri, x0, 0)
            lo_b, hi_b = _line_interval(tri, x1, 0)
            lo, hi = max(lo_a, lo_b, y0), min(hi_a, hi_b, y1)
            other = x1 - x0
        if lo > hi:
            continue
        score = ((hi - lo) * other, hi - lo)
        if score[0] > best_score[0] or (score[0] == best_score[0] and score[1] > best_score[1]):
            best_score = score
            best = (lo, y0, hi, y1, 0) if axis == 0 else (x0, lo, x1, hi, 1)
    return best


@njit(cache=True)
def rect_slice(ox, oy, heading, x0, y0, x1, y1):
    """Γ: the smallest circular slice about the sensor holding the rectangle.

    Returns (angle_lo, angle_hi, radius): beam angles relative to ``heading`` and the farthest
    corner's distance. The sensor is taken to lie outside the rectangle and within ±π/2 of it.
    """
    lo, hi, radius = np.inf, -np.inf, 0.0
    c, s = np.cos(heading), np.sin(heading)
    for k in range(4):
        dx = (x0 if k == 0 or k == 3 else x1) - ox
        dy = (y0 if k < 2 else y1) - oy
        r = np.hypot(dx, dy)
        radius = max(radius, r)
        if r == 0.0:
            continue
        a = np.arctan2(-s * dx + c * dy, c * dx + s * dy)
        lo, hi = min(lo, a), max(hi, a)
    return lo, hi, radius


Box = tuple[float, float, float, float]


def box_minus(box: Box, holes: list[Box]) -> list[Box]:
    """``box`` less the union of ``holes``, as boxes: one box minus one hole leaves up to four
    slabs (left, right, then below and above between them). Boxes are closed and may be
    degenerate (a FAR on a wall face is a segment): a slab is kept when it has extent along the
    axis it was cut on."""
    parts = [tuple(float(v) for v in box)]
    for hx0, hy0, hx1, hy1 in holes:
        rest = []
        for x0, y0, x1, y1 in parts:
            ix0, iy0, ix1, iy1 = max(x0, hx0), max(y0, hy0), min(x1, hx1), min(y1, hy1)
            if ix0 > ix1 or iy0 > iy1:
                rest.append((x0, y0, x1, y1))
                continue
            if ix0 > x0:
                rest.append((x0, y0, ix0, y1))
            if x1 > ix1:
                rest.append((ix1, y0, x1, y1))
            if iy0 > y0:
                rest.append((ix0, y0, ix1, iy0))
            if y1 > iy1:
                rest.append((ix0, iy1, ix1, y1))
        parts = rest
    return parts


@njit(cache=True, inline="always")
def box_slot(table, stored, rows, r):
    """Row r of ``rows`` in an open-addressing table of rows of ``stored`` (boxes as their
    bits, (N, 4) uint64; -1 marks an empty slot; ``box_table_size`` slots): the slot holding
    a row of the same box, to the bit, else the empty slot where it goes. For the tables that
    match boxes to the bit (map ids, the boxes that changed between evaluations)."""
    mask = table.shape[0] - 1
    h = np.int64(rows[r, 0] ^ (rows[r, 1] * np.uint64(3)) ^ (rows[r, 2] * np.uint64(5))
                 ^ (rows[r, 3] * np.uint64(7)))
    h ^= h >> 29
    h *= -4658895280553007687  # 0xBF58476D1CE4E5B9 as int64: splitmix64's mixer
    h ^= h >> 32
    i = h & mask
    while table[i] >= 0 and not (stored[table[i], 0] == rows[r, 0]
                                 and stored[table[i], 1] == rows[r, 1]
                                 and stored[table[i], 2] == rows[r, 2]
                                 and stored[table[i], 3] == rows[r, 3]):
        i = (i + 1) & mask
    return i


@njit(cache=True, inline="always")
def box_table_size(n):
    """Slots for a table of n boxes: a power of two, at most half full."""
    return 1 << max(4, int(np.ceil(np.log2(2 * n + 1))))


@njit(cache=True)
def boxes_within(ox, oy, boxes, limit):
    """The rows of ``boxes`` (x0, y0, x1, y1) whose nearest point lies within ``limit`` of
    (ox, oy), in order: no segment of that length from there can meet the others, so a
    scan's work need not grow with the map beyond its reach. The bound is widened by a hair:
    rounding can only keep a box too many."""
    limit = limit + 1e-9 * (1.0 + limit)
    keep = np.empty(boxes.shape[0], dtype=np.int64)
    count = 0
    for b in range(boxes.shape[0]):
        ex = max(boxes[b, 0] - ox, 0.0, ox - boxes[b, 2])
        ey = max(boxes[b, 1] - oy, 0.0, oy - boxes[b, 3])
        if ex * ex + ey * ey <= limit * limit:
            keep[count] = b
            count += 1
    return keep[:count]
