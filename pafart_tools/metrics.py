"""Map-quality metrics (``shared/design/ARCHITECTURE.md``, "Metrics"), computed exactly.

F is the model's occupied region (FAR boxes or occupied cells), O the true obstacles with the
world's boundary walls. Areas are exact polygon areas (shapely); distances are exact
point/box and box/box distances.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .geometry import ray_box_distance
from .types import Pose2D, Scan, WorldUpdate

__all__ = [
    "GROUND_TRUTH_METRICS",
    "GroundTruth",
    "beam_metrics",
    "false_occupied_area",
    "map_metrics",
    "phantom_count",
    "point_box_distances",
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


def _wall_distance(points: np.ndarray, bounds) -> np.ndarray:
    """Distance from points inside the bounds to the boundary walls."""
    x0, y0, x1, y1 = bounds
    return np.maximum(np.minimum.reduce([points[:, 0] - x0, points[:, 1] - y0,
                                         x1 - points[:, 0], y1 - points[:, 1]]), 0.0)


def _union(boxes: np.ndarray):
    import shapely

    if len(boxes) == 0:
        return shapely.Polygon()
    return shapely.union_all(shapely.box(boxes[:, 0], boxes[:, 1], boxes[:, 2], boxes[:, 3]))


def false_occupied_area(fars: np.ndarray, obstacles: np.ndarray, bounds, gap: float) -> float:
    """area((F ⊕ g) \\ (O ⊕ g)) inside the bounds; ⊕ g grows boxes by g (square corners).

    The boundary walls are part of O, so O ⊕ g holds the band of width g inside the bounds.
    """
    import shapely

    x0, y0, x1, y1 = bounds
    fars = np.asarray(fars, dtype=np.float64).reshape(-1, 4)
    if len(fars) == 0:
        return 0.0
    world = shapely.box(x0, y0, x1, y1)
    free = shapely.box(x0 + gap, y0 + gap, x1 - gap, y1 - gap) if 2 * gap < min(
        x1 - x0, y1 - y0) else shapely.Polygon()
    grown_f = _union(fars + np.array([-gap, -gap, gap, gap]))
    obstacles = np.asarray(obstacles, dtype=np.float64).reshape(-1, 4)
    grown_o = _union(obstacles + np.array([-gap, -gap, gap, gap]))
    wrong = grown_f.intersection(world).intersection(free).difference(grown_o)
    return float(wrong.area)


def phantom_count(fars: np.ndarray, obstacles: np.ndarray, bounds, tol: float) -> int:
    """FARs farther than tol from every true obstacle and from the boundary walls."""
    fars = np.asarray(fars, dtype=np.float64).reshape(-1, 4)
    if len(fars) == 0:
        return 0
    obstacles = np.asarray(obstacles, dtype=np.float64).reshape(-1, 4)
    x0, y0, x1, y1 = bounds
    wall = np.minimum.reduce([fars[:, 0] - x0, fars[:, 1] - y0, x1 - fars[:, 2],
                              y1 - fars[:, 3]])
    near = wall <= tol
    if len(obstacles):
        dx = np.maximum.reduce([obstacles[None, :, 0] - fars[:, None, 2],
                                fars[:, None, 0] - obstacles[None, :, 2],
                                np.zeros((len(fars), len(obstacles)))])
        dy = np.maximum.reduce([obstacles[None, :, 1] - fars[:, None, 3],
                                fars[:, None, 1] - obstacles[None, :, 3],
                                np.zeros((len(fars), len(obstacles)))])
        near |= (np.hypot(dx, dy) <= tol).any(axis=1)
    return int((~near).sum())


@dataclass
class GroundTruth:
    """The true world over time and the obstacle surface points the laser has observed.

    Observed points are kept per obstacle on a ``quantum`` lattice, so memory is bounded by the
    obstacles' perimeters, not by the log's length.
    """

    bounds: tuple[float, float, float, float]
    tol: float = 0.05
    quantum: float = 0.01
    present: dict[str, tuple] = field(default_factory=dict)
    removed: dict[str, tuple] = field(default_factory=dict)
    observed: dict[str, set] = field(default_factory=dict)

    def apply(self, update: WorldUpdate) -> None:
        for oid in update.removed:
            if oid in self.present:
                self.removed[oid] = self.present.pop(oid)
        for oid, rect in update.added.items():
            self.present[oid] = tuple(rect)
            self.removed.pop(oid, None)
            self.observed.pop(oid, None)

    def boxes(self) -> np.ndarray:
        return np.array(list(self.present.values()), dtype=np.float64).reshape(-1, 4)

    def observe(self, scan: Scan, sensor: Pose2D) -> None:
        """File each return (seen from the true sensor pose) under the surface it lies on."""
        r = scan.ranges_m
        valid = np.isfinite(r) & (r <= scan.range_max)
        if not valid.any():
            return
        a = sensor.theta + scan.angles_rad[valid]
        pts = np.stack([sensor.x + r[valid] * np.cos(a), sensor.y + r[valid] * np.sin(a)], 1)
        ids = list(self.present)
        dist = np.stack([_wall_distance(pts, self.bounds)]
                        + [point_box_distances(pts, np.array([self.present[i]])) for i in ids])
        nearest = dist.argmin(axis=0)
        ok = dist[nearest, np.arange(len(pts))] <= self.tol
        keys = np.round(pts / self.quantum).astype(np.int64)
        names = [WALLS, *ids]
        for k in np.flatnonzero(ok):
            self.observed.setdefault(names[nearest[k]], set()).add((keys[k, 0], keys[k, 1]))

    def surface_points(self, which: str) -> np.ndarray:
        """Observed points of obstacles that still exist (with the walls), or of removed ones."""
        names = [WALLS, *self.present] if which == "present" else list(self.removed)
        keys = [k for n in names for k in self.observed.get(n, ())]
        return np.array(keys, dtype=np.float64).reshape(-1, 2) * self.quantum


def map_metrics(fars: np.ndarray, truth: GroundTruth, gap: float) -> dict[str, float]:
    """The ground-truth metrics for the map F = ``fars`` against ``truth`` now."""
    fars = np.ascontiguousarray(fars, dtype=np.float64).reshape(-1, 4)
    obstacles = truth.boxes()
    kept = truth.surface_points("present")
    gone = truth.surface_points("removed")
    preservation = float((point_box_distances(kept, fars) <= truth.tol).mean()) if len(kept) \
        else float("nan")
    rejection = float((point_box_distances(gone, fars) > truth.tol).mean()) if len(gone) \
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


def beam_metrics(fars: np.ndarray, scan: Scan, sensor: Pose2D, tol: float) -> dict[str, float]:
    """Ground-truth-free: beams whose free part crosses F, and hits that F explains.

    A beam's free part runs from the sensor to ``tol`` short of its return, or to the maximum
    range for a no-return beam.
    """
    fars = np.ascontiguousarray(fars, dtype=np.float64).reshape(-1, 4)
    r = scan.ranges_m
    hit = np.isfinite(r) & (r <= scan.range_max)
    free_len = np.where(hit, r - tol, scan.range_max)
    a = sensor.theta + scan.angles_rad
    d = np.stack([np.cos(a), np.sin(a)], 1)
    origins = np.broadcast_to(np.array([sensor.x, sensor.y]), d.shape)
    crossing = ray_box_distance(origins, d, fars) < free_len if len(fars) else \
        np.zeros(len(r), dtype=bool)
    usable = free_len > 0
    contradiction = float(crossing[usable].mean()) if usable.any() else float("nan")
    pts = np.ascontiguousarray(origins[hit] + r[hit, None] * d[hit])
    coverage = float((point_box_distances(pts, fars) <= tol).mean()) if hit.any() \
        else float("nan")
    return {"beam_contradiction": contradiction, "hit_coverage": coverage}
