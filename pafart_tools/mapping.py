"""`MapLearner`: one scan in, map events out — the same object online (simulator) and offline.

Models behind one interface:

* ``pafartna``: PAFARTNA learning of laser and IR points (Section II) with the removal perception
  of Section V (CP, shrinking CDU, CDC split);
* ``fartna``: the same learner with removal perception off (the 1999 method);
* ``grid``: log-odds occupancy grid with ray-trace clearing, OctoMap's defaults.

FARs carry stable ids (``far_ids``): the PAFARTNA category index changes when eq. (6) moves the
last category into a pruned slot, the id does not.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
from numba import njit

from .errors import ConfigError
from .fart import PAFARTNA
from .geometry import Scaling, box_minus
from .perception import (
    PRUNE,
    SPLIT,
    PerceptionParams,
    removal_decisions,
    scan_points_unit,
    sensor_pose,
)
from .settings import apply_settings
from .types import Pose2D, Step

__all__ = ["MODELS", "LearnerParams", "MapEvent", "MapLearner", "parse_settings"]

MODELS = ("pafartna", "fartna", "grid")


# name -> (lowest, highest, the range as the error states it); "(" / ")" exclude the bound.
PARAMETER_RANGES: dict[str, tuple[float, float, str]] = {
    "max_far_size": (0.0, 100.0, "(0, 100] m"),
    "rho": (-math.inf, 1.0, "[0, 1], or < 0 to derive it from max_far_size"),
    "alpha": (0.0, 1e3, "(0, 1000]"),
    "margin": (0.0, 100.0, "[0, 100] m"),
    "min_range": (0.0, 100.0, "[0, 100] m"),
    "filter_distance": (0.0, 10.0, "(0, 10] m"),
    "removal_margin": (0.0, 10.0, "[0, 10] m"),
    "min_cut": (0.0, 10.0, "[0, 10] m"),
    "sector_deg": (0.0, 180.0, "(0, 180] degrees"),
    "perceptual_range": (0.0, 1000.0, "(0, 1000] m"),
    "grid_resolution": (0.005, 100.0, "[0.005, 100] m"),
    **{name: (0.0, 1.0, "(0, 1)") for name in ("grid_hit", "grid_miss", "grid_clamp_min",
                                                "grid_clamp_max", "grid_threshold")},
}
GRID_MAX_CELLS = 200_000_000  # 0.8 GB of float32 log-odds


@dataclass(frozen=True)
class LearnerParams:
    """Every learner parameter; ``pafart replay --set name=value`` sets any of them."""

    max_far_size: float = 0.6  # m: bound on width + height of a FAR, gives the vigilance
    rho: float = -1.0  # vigilance; < 0 means derived from max_far_size
    alpha: float = 0.001
    margin: float = 0.5  # m around the world bounds that FART space covers
    use_ir: bool = True
    preserve_order: bool = False  # prune with eq. (8) instead of (6)-(7)
    # perception (Section V), defaults and meaning in PerceptionParams
    min_range: float = PerceptionParams.min_range
    filter_isolated: bool = PerceptionParams.filter_isolated
    filter_median: bool = PerceptionParams.filter_median
    filter_distance: float = PerceptionParams.filter_distance
    removal_margin: float = PerceptionParams.removal_margin
    min_cut: float = PerceptionParams.min_cut
    sector_deg: float = PerceptionParams.sector_deg
    perceptual_range: float = PerceptionParams.perceptual_range
    grid_resolution: float = 0.05
    grid_hit: float = 0.7
    grid_miss: float = 0.4
    grid_clamp_min: float = 0.12
    grid_clamp_max: float = 0.97
    grid_threshold: float = 0.5
    grid_clear_no_return: bool = False

    def __post_init__(self) -> None:
        for name, (lo, hi, text) in PARAMETER_RANGES.items():
            value = getattr(self, name)
            if not (math.isfinite(value) and lo <= value <= hi) or \
                    (text.startswith("(") and value == lo) or (text.endswith(")") and value == hi):
                raise ConfigError(f"parameter {name} = {value!r} is out of range: {text}")

    @property
    def perception(self) -> PerceptionParams:
        return PerceptionParams(**{f.name: getattr(self, f.name)
                                   for f in fields(PerceptionParams)})


def parse_settings(settings: Iterable[str], base: LearnerParams | None = None) -> LearnerParams:
    """Apply ``name=value`` strings; unknown names are refused with the list of valid ones."""
    return apply_settings(base or LearnerParams(), settings)


class MapEvent(NamedTuple):
    """created | grown | shrunk | split | pruned, with the FAR's stable id and world box.

    ``rect`` is the FAR's box after the event (for ``pruned``, the box that went). ``freed``
    is the region the laser showed free and the map gave up: the whole box for ``pruned``; for
    ``shrunk`` the old box less what remains of it (the kept box and, with a split, the new
    piece, whose own ``split`` event frees nothing). Planning forgets what it learned there.
    """

    kind: str
    far_id: int
    rect: tuple[float, float, float, float]
    freed: tuple[tuple[float, float, float, float], ...] = ()


class MapLearner:
    """Learn a map of occupied space from a stream of ``Step``s."""

    def __init__(self, model: str, bounds, params: LearnerParams | None = None, *,
                 laser_mount: Pose2D = Pose2D(0.0, 0.0, 0.0),  # noqa: B008 - immutable
                 ir_mount: Pose2D = Pose2D(0.0, 0.0, 0.0)) -> None:  # noqa: B008
        if model not in MODELS:
            raise ConfigError(f"unknown model {model!r}; choose one of {', '.join(MODELS)}")
        self.model = model
        self.params = params or LearnerParams()
        self.bounds = tuple(float(v) for v in bounds)
        self.laser_mount = laser_mount
        self.ir_mount = ir_mount
        self.scaling = Scaling(self.bounds, self.params.margin)
        self.points_learned = 0
        self.points_dropped = 0
        self.scans = 0
        self._perception = self.params.perception
        if model == "grid":
            self._grid = _Grid(self.scaling, self.params)
        else:
            self.net = PAFARTNA(dim=2, rho=self.vigilance, alpha=self.params.alpha)
            self.far_ids: list[int] = []
            self._next_id = 0
            self._rects: np.ndarray | None = None

    @property
    def vigilance(self) -> float:
        """rho from (5): |R| <= (1 − rho)·M, with max_far_size metres = |R| in FART units."""
        if self.params.rho >= 0:
            return self.params.rho
        return max(0.0, 1.0 - self.scaling.size_to_unit(self.params.max_far_size) / 2)

    @property
    def n_categories(self) -> int:
        return self._grid.n_occupied() if self.model == "grid" else self.net.n_categories

    def rects(self) -> np.ndarray:
        """(N, 4) world boxes of the occupied region: FARs, or merged occupied grid cells."""
        if self.model == "grid":
            return self._grid.rects()
        if self._rects is None:
            net, s = self.net, self.scaling
            self._rects = _world_boxes(net.weights, net.n_categories, s.origin[0],
                                       s.origin[1], s.scale)
        return self._rects

    def model_bytes(self) -> int:
        """Memory the map needs: 4 float64 per FAR, or one float32 log-odds per grid cell."""
        if self.model == "grid":
            return self._grid.logodds.size * 4
        return self.net.n_categories * 4 * 8

    # ---- learning ----------------------------------------------------------------------------

    def update(self, step: Step, pose: Pose2D) -> list[MapEvent]:
        """One step: perceive removals with the laser, then learn the laser and IR points."""
        self.scans += 1
        events: list[MapEvent] = []
        laser = sensor_pose(pose, self.laser_mount)
        if self.model == "grid":
            if step.laser is not None:
                self.points_learned += self._grid.insert(step.laser, laser)
            if step.ir is not None and self.params.use_ir:
                self.points_learned += self._grid.insert(step.ir, sensor_pose(pose, self.ir_mount))
            return events
        if self.model == "pafartna" and step.laser is not None:
            events += self._perceive_removals(step, laser)
        points = self._points(step, pose, laser)
        if len(points):
            events += self._learn(points)
        return events

    def update_many(self, steps: Iterable[Step], poses: Iterable[Pose2D]) -> list[MapEvent]:
        """Several steps; the same map as ``update`` one by one (FARTNA learns them in one go)."""
        steps, poses = list(steps), list(poses)
        if self.model != "fartna":
            return [e for s, p in zip(steps, poses, strict=True) for e in self.update(s, p)]
        self.scans += len(steps)
        chunks = [self._points(s, p, sensor_pose(p, self.laser_mount))
                  for s, p in zip(steps, poses, strict=True)]
        chunks = [c for c in chunks if len(c)]
        return self._learn(np.concatenate(chunks)) if chunks else []

    def _points(self, step: Step, pose: Pose2D, laser: Pose2D) -> np.ndarray:
        """The step's laser and IR points in FART space; points outside it are counted."""
        perception, origin, scale = self._perception, self.scaling.origin, self.scaling.scale
        parts = []
        if step.laser is not None:
            parts.append(scan_points_unit(step.laser, laser, perception, origin, scale))
        if step.ir is not None and self.params.use_ir:
            parts.append(scan_points_unit(step.ir, sensor_pose(pose, self.ir_mount), perception,
                                          origin, scale))
        for _, dropped in parts:
            self.points_dropped += dropped
        if len(parts) == 1:
            return parts[0][0]
        return np.concatenate([p for p, _ in parts]) if parts else np.empty((0, 2))

    def _learn(self, unit_points: np.ndarray) -> list[MapEvent]:
        net = self.net
        n_before = net.n_categories
        before = net.weights.copy()
        net.learn_many(unit_points, check=False)
        self.points_learned += len(unit_points)
        touched = np.flatnonzero((net.weights[:n_before] != before).any(axis=1))
        if len(touched) or net.n_categories > n_before:
            self._rects = None
        events = []
        if net.n_categories > n_before:
            new = self.rects()[n_before:].tolist()
            for rect in new:
                events.append(MapEvent("created", self._next_id, tuple(rect)))
                self.far_ids.append(self._next_id)
                self._next_id += 1
        if len(touched):
            ids = self.far_ids
            events += [MapEvent("grown", ids[j], tuple(rect))
                       for j, rect in zip(touched.tolist(), self.rects()[touched].tolist(),
                                          strict=True)]
        return events

    def _perceive_removals(self, step: Step, laser: Pose2D) -> list[MapEvent]:
        if self.net.n_categories == 0:
            return []
        rects = self.rects()
        decisions = removal_decisions(rects, step.laser, laser, self._perception)
        events: list[MapEvent] = []
        # Highest index first, so that eq. (6) only ever moves categories already decided.
        for d in sorted(decisions, key=lambda d: -d.index):
            far_id = self.far_ids[d.index]
            if d.action == PRUNE:
                self._prune(d.index)
                box = tuple(rects[d.index])
                events.append(MapEvent("pruned", far_id, box, (box,)))
                continue
            lo, hi = self.scaling.rect_to_unit(d.keep)
            self.net.direct_update(d.index, lo, hi)
            remains = [d.keep] if d.new is None else [d.keep, d.new]
            events.append(MapEvent("shrunk", far_id, tuple(d.keep),
                                   tuple(box_minus(tuple(rects[d.index]), remains))))
            if d.action == SPLIT:
                lo, hi = self.scaling.rect_to_unit(d.new)
                self.net.direct_create(lo, hi)
                self.far_ids.append(self._next_id)
                events.append(MapEvent("split", self._next_id, tuple(d.new)))
                self._next_id += 1
        if decisions:
            self._rects = None
        return events

    def _prune(self, j: int) -> None:
        self._rects = None
        self.net.prune(j, preserve_order=self.params.preserve_order)
        if self.params.preserve_order:
            del self.far_ids[j]
        else:
            self.far_ids[j] = self.far_ids[-1]
            self.far_ids.pop()


@njit(cache=True)
def _world_boxes(w, n, ox, oy, scale):
    """World boxes (x0, y0, x1, y1) of the first n complement-coded 2-D categories.

    The same numbers as ``Scaling.rects_to_world(PAFARTNA.rectangles())``: v = max(1 − v^c, u).
    """
    out = np.empty((n, 4))
    for j in range(n):
        u0, u1 = w[j, 0], w[j, 1]
        v0, v1 = max(1.0 - w[j, 2], u0), max(1.0 - w[j, 3], u1)
        out[j, 0], out[j, 1] = u0 / scale + ox, u1 / scale + oy
        out[j, 2], out[j, 3] = v0 / scale + ox, v1 / scale + oy
    return out


# ---- occupancy grid baseline -----------------------------------------------------------------


def _logit(p: float) -> float:
    return math.log(p / (1.0 - p))


class _Grid:
    """OctoMap-style log-odds grid: per scan, every cell a beam crosses gets one miss and every
    end cell one hit (a hit wins over a miss in the same scan), clamped."""

    def __init__(self, scaling: Scaling, params: LearnerParams) -> None:
        p = params
        self.res = p.grid_resolution
        x0, y0, x1, y1 = scaling.bounds
        self.x0, self.y0 = x0 - p.margin, y0 - p.margin
        self.nx = math.ceil((x1 - x0 + 2 * p.margin) / self.res)
        self.ny = math.ceil((y1 - y0 + 2 * p.margin) / self.res)
        if self.nx * self.ny > GRID_MAX_CELLS:
            raise ConfigError(f"a grid of {self.nx} x {self.ny} cells of {self.res:g} m over this "
                              f"world is more than {GRID_MAX_CELLS:.0e} cells; raise "
                              "grid_resolution")
        self.logodds = np.zeros((self.nx, self.ny), dtype=np.float32)
        self.touched = np.zeros((self.nx, self.ny), dtype=np.int64)
        self.scan_id = 0
        self.l_hit, self.l_miss = _logit(p.grid_hit), _logit(p.grid_miss)
        self.l_min, self.l_max = _logit(p.grid_clamp_min), _logit(p.grid_clamp_max)
        self.l_occ = _logit(p.grid_threshold)
        self.clear_no_return = p.grid_clear_no_return

    def insert(self, scan, sensor: Pose2D) -> int:
        """Ray-trace one scan (in counter-clockwise beam order); return its number of returns."""
        scan = scan.counter_clockwise()
        self.scan_id += 2
        _grid_insert(self.logodds, self.touched, self.scan_id, self.x0, self.y0, self.res,
                     sensor.x, sensor.y, sensor.theta + scan.angles_rad, scan.ranges_m,
                     scan.range_max, self.clear_no_return, self.l_hit, self.l_miss,
                     self.l_min, self.l_max)
        r = scan.ranges_m
        return int((np.isfinite(r) & (r <= scan.range_max)).sum())

    def occupied(self) -> np.ndarray:
        return self.logodds > self.l_occ

    def n_occupied(self) -> int:
        return int(self.occupied().sum())

    def rects(self) -> np.ndarray:
        """Occupied cells merged into runs along x, one box per run (same union)."""
        occ = self.occupied().astype(np.int8)
        edges = np.diff(np.pad(occ, ((1, 1), (0, 0))), axis=0).T  # (ny, nx + 1)
        rows, starts = np.nonzero(edges == 1)  # row-major: runs come out in the same order
        _, ends = np.nonzero(edges == -1)
        return np.column_stack([self.x0 + starts * self.res, self.y0 + rows * self.res,
                                self.x0 + ends * self.res, self.y0 + (rows + 1) * self.res])


@njit(cache=True)
def _grid_insert(logodds, touched, scan_id, x0, y0, res, sx, sy, angles, ranges, range_max,
                 clear_no_return, l_hit, l_miss, l_min, l_max):
    nx, ny = logodds.shape
    hit_mark, free_mark = scan_id, scan_id - 1
    cells = []
    for k in range(len(angles)):
        r = ranges[k]
        hit = np.isfinite(r) and r <= range_max
        if not hit and not clear_no_return:
            continue
        length = r if hit else range_max
        dx, dy = np.cos(angles[k]), np.sin(angles[k])
        ex, ey = sx + length * dx, sy + length * dy
        cx, cy = int(np.floor((sx - x0) / res)), int(np.floor((sy - y0) / res))
        tx, ty = int(np.floor((ex - x0) / res)), int(np.floor((ey - y0) / res))
        step_x = 1 if dx > 0 else -1
        step_y = 1 if dy > 0 else -1
        t_max_x = (x0 + (cx + (1 if dx > 0 else 0)) * res - sx) / dx if dx != 0 else np.inf
        t_max_y = (y0 + (cy + (1 if dy > 0 else 0)) * res - sy) / dy if dy != 0 else np.inf
        t_dx = res / abs(dx) if dx != 0 else np.inf
        t_dy = res / abs(dy) if dy != 0 else np.inf
        for _ in range(nx + ny + 2):  # Amanatides-Woo traversal up to the end cell
            if cx == tx and cy == ty:
                break
            if 0 <= cx < nx and 0 <= cy < ny and touched[cx, cy] < free_mark:
                touched[cx, cy] = free_mark
                cells.append((cx, cy))
            if t_max_x < t_max_y:
                cx += step_x
                t_max_x += t_dx
            else:
                cy += step_y
                t_max_y += t_dy
        if 0 <= tx < nx and 0 <= ty < ny:
            if hit:
                if touched[tx, ty] < free_mark:
                    cells.append((tx, ty))
                touched[tx, ty] = hit_mark
            elif touched[tx, ty] < free_mark:
                touched[tx, ty] = free_mark
                cells.append((tx, ty))
    for i, j in cells:
        if touched[i, j] == hit_mark:
            logodds[i, j] = min(l_max, logodds[i, j] + l_hit)
        else:
            logodds[i, j] = max(l_min, logodds[i, j] + l_miss)
