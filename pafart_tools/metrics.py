"""Map-quality metrics (``shared/design/ARCHITECTURE.md``, "Metrics"), computed exactly.

F is the model's occupied region (FAR boxes or occupied cells), O the true obstacles with the
world's boundary walls. Areas are exact areas of unions of boxes, computed by a sweep in numba
(shapely gives the same numbers, 1000 times slower: it is the tests' reference); distances
are exact point/box and box/box distances.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .geometry import ray_box_entry
from .types import Pose2D, Scan, WorldUpdate

__all__ = [
    "GROUND_TRUTH_METRICS",
    "GroundTruth",
    "beam_metrics",
    "false_occupied_area",
    "map_metrics",
    "phantom_count",
    "point_box_distances",
    "points_near_boxes",
]

GROUND_TRUTH_METRICS = ("false_occupied_area", "false_occupied_area_raw", "phantom_fars",
                        "preservation", "rejection", "map_f1")
WALLS = "__walls__"


@njit(cache=True)
def point_box_distances(points, boxes):
    """Distance from each point to the nearest box (inf with no boxes)."""
    out = np.full(points.shape[0], np.inf)
    for i in range(points.shape[0]):
        px, py = points[i, 0], points[i, 1]
        best = np.inf
        for k in range(boxes.shape[0]):
            dx = max(boxes[k, 0] - px, 0.0, px - boxes[k, 2])
            dy = max(boxes[k, 1] - py, 0.0, py - boxes[k, 3])
            d = np.hypot(dx, dy)
            if d < best:
                best = d
                if d == 0.0:
                    break
        out[i] = best
    return out


@njit(cache=True)
def points_near_boxes(points, boxes, tol):
    """For each point, whether some box lies within ``tol`` of it (exact distance test).

    Boxes grown by ``tol`` are filed in a uniform grid over the points' extent, so each point
    tests only the boxes filed in its own cell: linear in points + boxes, not their product.
    """
    n, m = points.shape[0], boxes.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    if n == 0 or m == 0:
        return out
    x0, y0 = points[:, 0].min(), points[:, 1].min()
    x1, y1 = points[:, 0].max(), points[:, 1].max()
    side = max(4 * tol, 0.25, max(x1 - x0, y1 - y0) / 256)
    nx, ny = int((x1 - x0) / side) + 1, int((y1 - y0) / side) + 1
    counts = np.zeros(nx * ny + 1, dtype=np.int64)
    for stage in range(2):
        if stage == 1:
            for c in range(1, nx * ny + 1):
                counts[c] += counts[c - 1]
            filed = np.empty(counts[nx * ny], dtype=np.int64)
            fill = counts[:-1].copy()
        for k in range(m):
            i0 = max(int((boxes[k, 0] - tol - x0) / side), 0)
            i1 = min(int((boxes[k, 2] + tol - x0) / side), nx - 1)
            j0 = max(int((boxes[k, 1] - tol - y0) / side), 0)
            j1 = min(int((boxes[k, 3] + tol - y0) / side), ny - 1)
            for i in range(i0, i1 + 1):
                for j in range(j0, j1 + 1):
                    if stage == 0:
                        counts[i * ny + j + 1] += 1
                    else:
                        filed[fill[i * ny + j]] = k
                        fill[i * ny + j] += 1
    for p in range(n):
        px, py = points[p, 0], points[p, 1]
        c = int((px - x0) / side) * ny + int((py - y0) / side)
        for q in range(counts[c], counts[c + 1]):
            k = filed[q]
            dx = max(boxes[k, 0] - px, 0.0, px - boxes[k, 2])
            dy = max(boxes[k, 1] - py, 0.0, py - boxes[k, 3])
            if dx * dx + dy * dy <= tol * tol:
                out[p] = True
                break
    return out


@njit(cache=True)
def _covered_minus_area(cover, minus, clip):
    """area((∪cover ∩ clip) \\ ∪minus), exactly, by a sweep over the boxes' own coordinates.

    The plane is cut at every box edge into cells on which each union is constant; each box
    paints its cells through a 2-D difference array. No sampling: the result equals the
    polygon area up to floating-point rounding (``tests/test_metrics.py`` checks it against
    shapely).
    """
    nc, nm = cover.shape[0], minus.shape[0]
    xs = np.empty(2 * (nc + nm) + 2)
    ys = np.empty(2 * (nc + nm) + 2)
    n = 0
    for boxes, count in ((cover, nc), (minus, nm)):
        for k in range(count):
            xs[n] = min(max(boxes[k, 0], clip[0]), clip[2])
            ys[n] = min(max(boxes[k, 1], clip[1]), clip[3])
            xs[n + 1] = min(max(boxes[k, 2], clip[0]), clip[2])
            ys[n + 1] = min(max(boxes[k, 3], clip[1]), clip[3])
            n += 2
    xs[n], xs[n + 1], ys[n], ys[n + 1] = clip[0], clip[2], clip[1], clip[3]
    xs = np.unique(xs[: n + 2])
    ys = np.unique(ys[: n + 2])
    grid_c = np.zeros((len(xs), len(ys)), dtype=np.int32)
    grid_m = np.zeros((len(xs), len(ys)), dtype=np.int32)
    for boxes, count, grid in ((cover, nc, grid_c), (minus, nm, grid_m)):
        for k in range(count):
            i0 = np.searchsorted(xs, min(max(boxes[k, 0], clip[0]), clip[2]))
            i1 = np.searchsorted(xs, min(max(boxes[k, 2], clip[0]), clip[2]))
            j0 = np.searchsorted(ys, min(max(boxes[k, 1], clip[1]), clip[3]))
            j1 = np.searchsorted(ys, min(max(boxes[k, 3], clip[1]), clip[3]))
            if i0 < i1 and j0 < j1:
                grid[i0, j0] += 1
                grid[i1, j0] -= 1
                grid[i0, j1] -= 1
                grid[i1, j1] += 1
    area = 0.0
    for grid in (grid_c, grid_m):
        for i in range(len(xs)):
            for j in range(1, len(ys)):
                grid[i, j] += grid[i, j - 1]
        for i in range(1, len(xs)):
            for j in range(len(ys)):
                grid[i, j] += grid[i - 1, j]
    for i in range(len(xs) - 1):
        for j in range(len(ys) - 1):
            if grid_c[i, j] > 0 and grid_m[i, j] == 0:
                area += (xs[i + 1] - xs[i]) * (ys[j + 1] - ys[j])
    return area


def false_occupied_area(fars: np.ndarray, obstacles: np.ndarray, bounds, gap: float) -> float:
    """area((F ⊕ g) \\ (O ⊕ g)) inside the bounds; ⊕ g grows boxes by g (square corners).

    The boundary walls are part of O, so O ⊕ g holds the band of width g inside the bounds.
    """
    x0, y0, x1, y1 = (float(v) for v in bounds)
    fars = np.asarray(fars, dtype=np.float64).reshape(-1, 4)
    if len(fars) == 0 or 2 * gap >= min(x1 - x0, y1 - y0):
        return 0.0
    grow = np.array([-gap, -gap, gap, gap])
    obstacles = np.asarray(obstacles, dtype=np.float64).reshape(-1, 4)
    clip = np.array([x0 + gap, y0 + gap, x1 - gap, y1 - gap])
    return float(_covered_minus_area(np.ascontiguousarray(fars + grow),
                                     np.ascontiguousarray(obstacles + grow), clip))


def phantom_count(fars: np.ndarray, obstacles: np.ndarray, bounds, tol: float) -> int:
    """FARs farther than tol from every true obstacle and from the boundary walls."""
    fars = np.ascontiguousarray(fars, dtype=np.float64).reshape(-1, 4)
    obstacles = np.ascontiguousarray(obstacles, dtype=np.float64).reshape(-1, 4)
    return int(_phantoms(fars, obstacles, np.asarray(bounds, dtype=np.float64), tol))


@njit(cache=True)
def _phantoms(fars, obstacles, bounds, tol):
    count = 0
    for j in range(fars.shape[0]):
        x0, y0, x1, y1 = fars[j, 0], fars[j, 1], fars[j, 2], fars[j, 3]
        near = min(x0 - bounds[0], y0 - bounds[1], bounds[2] - x1, bounds[3] - y1) <= tol
        for k in range(obstacles.shape[0]):
            if near:
                break
            dx = max(obstacles[k, 0] - x1, x0 - obstacles[k, 2], 0.0)
            dy = max(obstacles[k, 1] - y1, y0 - obstacles[k, 3], 0.0)
            near = dx * dx + dy * dy <= tol * tol
        count += not near
    return count


_CELL_BITS = 24
_CELL_OFFSET = 1 << (_CELL_BITS - 1)
_CELL_MASK = (1 << _CELL_BITS) - 1


class GroundTruth:
    """The true world over time and the obstacle surface points the laser has observed.

    Observed points are kept as unique cells of a ``quantum`` lattice tagged with the surface
    they lie on, so memory is bounded by the obstacles' perimeters, not by the log's length.
    A cell key packs the surface label (16 bits) and the cell's x and y (24 bits each).
    """

    def __init__(self, bounds, tol: float = 0.05, quantum: float = 0.01) -> None:
        self.bounds = tuple(float(v) for v in bounds)
        self.tol, self.quantum = float(tol), float(quantum)
        self.present: dict[str, tuple] = {}
        self.removed: dict[str, tuple] = {}
        self._boxes = np.empty((0, 4))
        self._labels: dict[str, int] = {WALLS: 0}
        self._box_labels = np.zeros(0, dtype=np.int64)
        self._observed = np.empty(0, dtype=np.int64)
        self._pending: list[np.ndarray] = []

    def apply(self, update: WorldUpdate) -> None:
        for oid in update.removed:
            if oid in self.present:
                self.removed[oid] = self.present.pop(oid)
        for oid, rect in update.added.items():
            self.present[oid] = tuple(rect)
            self.removed.pop(oid, None)
            if oid in self._labels:  # an id used again is a new object: forget the old one
                keys = self._merged()
                self._observed = keys[(keys >> 2 * _CELL_BITS) != self._labels[oid]]
            self._labels.setdefault(oid, len(self._labels))
        self._boxes = np.array(list(self.present.values()), dtype=np.float64).reshape(-1, 4)
        self._box_labels = np.array([self._labels[o] for o in self.present], dtype=np.int64)

    def boxes(self) -> np.ndarray:
        return self._boxes

    def observe(self, scan: Scan, sensor: Pose2D) -> None:
        """File each return (seen from the true sensor pose) under the surface it lies on."""
        self._pending.append(_observed_keys(
            np.ascontiguousarray(scan.ranges_m, dtype=np.float64), scan.angle_min,
            scan.angle_increment, scan.range_max, sensor.x, sensor.y, sensor.theta,
            self._boxes, self._box_labels, np.array(self.bounds), self.tol, self.quantum))

    def _merged(self) -> np.ndarray:
        """The sorted unique keys: new keys are deduplicated alone, then merged in."""
        if self._pending:
            new = np.unique(np.concatenate(self._pending))
            self._pending = []
            at = np.searchsorted(self._observed, new)
            seen = at < len(self._observed)
            seen[seen] = self._observed[at[seen]] == new[seen]
            if not seen.all():
                self._observed = np.insert(self._observed, at[~seen], new[~seen])
        return self._observed

    def surface_points(self, which: str) -> np.ndarray:
        """Observed points of obstacles that still exist (with the walls), or of removed ones."""
        names = [WALLS, *self.present] if which == "present" else list(self.removed)
        keys = self._merged()
        wanted = np.array([self._labels[n] for n in names], dtype=np.int64)
        keys = keys[np.isin(keys >> 2 * _CELL_BITS, wanted)]
        ix = ((keys >> _CELL_BITS) & _CELL_MASK) - _CELL_OFFSET
        iy = (keys & _CELL_MASK) - _CELL_OFFSET
        return np.stack([ix, iy], 1).astype(np.float64) * self.quantum


@njit(cache=True)
def _observed_keys(ranges, angle_min, increment, range_max, sx, sy, stheta, boxes, labels,
                   bounds, tol, quantum):
    out = np.empty(ranges.shape[0], dtype=np.int64)
    n = 0
    for k in range(ranges.shape[0]):
        r = ranges[k]
        if not (np.isfinite(r) and r <= range_max):
            continue
        a = stheta + angle_min + increment * k
        px, py = sx + r * np.cos(a), sy + r * np.sin(a)
        best = max(min(px - bounds[0], py - bounds[1], bounds[2] - px, bounds[3] - py), 0.0)
        label = 0
        for b in range(boxes.shape[0]):
            dx = max(boxes[b, 0] - px, 0.0, px - boxes[b, 2])
            dy = max(boxes[b, 1] - py, 0.0, py - boxes[b, 3])
            d = np.sqrt(dx * dx + dy * dy)
            if d < best:
                best, label = d, labels[b]
        if best <= tol:
            ix = int(np.round(px / quantum)) + _CELL_OFFSET
            iy = int(np.round(py / quantum)) + _CELL_OFFSET
            out[n] = (label << (2 * _CELL_BITS)) | ((ix & _CELL_MASK) << _CELL_BITS) | \
                (iy & _CELL_MASK)
            n += 1
    return out[:n]


def map_metrics(fars: np.ndarray, truth: GroundTruth, gap: float) -> dict[str, float]:
    """The ground-truth metrics for the map F = ``fars`` against ``truth`` now."""
    fars = np.ascontiguousarray(fars, dtype=np.float64).reshape(-1, 4)
    obstacles = truth.boxes()
    kept = truth.surface_points("present")
    gone = truth.surface_points("removed")
    preservation = float(points_near_boxes(kept, fars, truth.tol).mean()) if len(kept) \
        else float("nan")
    rejection = float((~points_near_boxes(gone, fars, truth.tol)).mean()) if len(gone) \
        else float("nan")
    if np.isnan(rejection):
        f1 = preservation
    elif preservation + rejection > 0:
        f1 = 2 * preservation * rejection / (preservation + rejection)
    else:
        f1 = 0.0
    return {
        "false_occupied_area": false_occupied_area(fars, obstacles, truth.bounds, gap),
        "false_occupied_area_raw": false_occupied_area(fars, obstacles, truth.bounds, 0.0),
        "phantom_fars": phantom_count(fars, obstacles, truth.bounds, truth.tol),
        "preservation": preservation,
        "rejection": rejection,
        "map_f1": f1,
    }


@njit(cache=True)
def _beam_kernel(ox, oy, angles, ranges, range_max, boxes, tol):
    """Per beam: does its free part cross a box, and is its hit within tol of a box."""
    n = angles.shape[0]
    crossing = np.zeros(n, dtype=np.bool_)
    explained = np.zeros(n, dtype=np.bool_)
    hit = np.zeros(n, dtype=np.bool_)
    for k in range(n):
        r = ranges[k]
        hit[k] = np.isfinite(r) and r <= range_max
        free = r - tol if hit[k] else 0.0  # no-return beams are not judged
        dx, dy = np.cos(angles[k]), np.sin(angles[k])
        hx, hy = ox + r * dx, oy + r * dy
        for b in range(boxes.shape[0]):
            x0, y0, x1, y1 = boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]
            if hit[k] and not explained[k]:
                ex = max(x0 - hx, 0.0, hx - x1)
                ey = max(y0 - hy, 0.0, hy - y1)
                if ex * ex + ey * ey <= tol * tol:
                    explained[k] = True
            if not crossing[k] and free > 0:
                crossing[k] = ray_box_entry(ox, oy, dx, dy, x0, y0, x1, y1) < free
    return crossing, explained, hit


def beam_metrics(fars: np.ndarray, scan: Scan, sensor: Pose2D, tol: float) -> dict[str, float]:
    """Ground-truth-free: beams whose free part crosses F, and hits that F explains.

    A beam's free part runs from the sensor to ``tol`` short of its return; no-return beams
    are left out (how far they saw is not known).
    """
    fars = np.ascontiguousarray(fars, dtype=np.float64).reshape(-1, 4)
    r = np.ascontiguousarray(scan.ranges_m, dtype=np.float64)
    crossing, explained, hit = _beam_kernel(sensor.x, sensor.y, sensor.theta + scan.angles_rad,
                                            r, scan.range_max, fars, tol)
    usable = hit & (r - tol > 0)
    contradiction = float(crossing[usable].mean()) if usable.any() else float("nan")
    coverage = float(explained[hit].mean()) if hit.any() else float("nan")
    return {"beam_contradiction": contradiction, "hit_coverage": coverage}
