"""Axis-aligned boxes and rays: the exact geometry that the simulator and perception share.

Boxes are arrays ``(..., 4)`` of ``x0, y0, x1, y1`` in metres; rays are origins and unit
directions ``(..., 2)``. Every function is vectorised over rays (and boxes) and exact up to
floating-point rounding: no sampling, no grids.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["cast_rays", "disc_clearance", "ray_box_distance", "ray_exit_distance"]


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
                if dx != 0.0:
                    t1, t2 = (boxes[k, 0] - ox) / dx, (boxes[k, 2] - ox) / dx
                    tin, tout = min(t1, t2), max(t1, t2)
                elif boxes[k, 0] <= ox <= boxes[k, 2]:
                    tin, tout = -np.inf, np.inf
                else:
                    continue
                if dy != 0.0:
                    t1, t2 = (boxes[k, 1] - oy) / dy, (boxes[k, 3] - oy) / dy
                    tin, tout = max(tin, min(t1, t2)), min(tout, max(t1, t2))
                elif not boxes[k, 1] <= oy <= boxes[k, 3]:
                    continue
                if tin <= tout and tout >= 0.0:
                    best = min(best, max(tin, 0.0))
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


def _ray_circle(p: np.ndarray, d: np.ndarray, centres: np.ndarray, r: float) -> np.ndarray:
    rel = centres - p
    b = rel @ d
    c = np.einsum("ij,ij->i", rel, rel) - r * r
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        t = b - np.sqrt(disc)
    t = np.where(c <= 0.0, 0.0, t)
    return np.where((disc >= 0.0) & ((b >= 0.0) | (c <= 0.0)), np.maximum(t, 0.0), np.inf)


def disc_clearance(position, heading: float, radius: float, boxes: np.ndarray, bounds) -> float:
    """How far a disc of ``radius`` at ``position`` can move along ``heading`` before touching.

    Exact: a box grown by a disc is the union of two grown boxes and four corner circles.
    """
    p = np.asarray(position, dtype=np.float64)
    d = np.array([np.cos(heading), np.sin(heading)])
    x0, y0, x1, y1 = (float(v) for v in bounds)
    best = float(ray_exit_distance(p, d, (x0 + radius, y0 + radius, x1 - radius, y1 - radius)))
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    if len(boxes):
        r = radius
        grown_x = boxes + np.array([-r, 0.0, r, 0.0])
        grown_y = boxes + np.array([0.0, -r, 0.0, r])
        corners = boxes[:, [0, 1, 0, 3, 2, 1, 2, 3]].reshape(-1, 2)
        best = min(
            best,
            float(ray_box_distance(p, d, grown_x)),
            float(ray_box_distance(p, d, grown_y)),
            float(_ray_circle(p, d, corners, r).min()),
        )
    return best
