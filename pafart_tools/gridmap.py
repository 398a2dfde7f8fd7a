"""``grid``: the occupancy-grid baseline, a log-odds grid with ray-trace clearing and OctoMap's
defaults, registered as a map model like PAFARTNA."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from .errors import ConfigError
from .models import MapEvent
from .perception import sensor_pose
from .settings import apply_settings, check_ranges
from .types import Pose2D, Step

__all__ = ["GridModel", "GridParams", "grid"]

GRID_MAX_CELLS = 200_000_000  # 0.8 GB of float32 log-odds

PARAMETER_RANGES: dict[str, tuple[float, float, str]] = {
    "margin": (0.0, 100.0, "[0, 100] m"),
    "grid_resolution": (0.005, 100.0, "[0.005, 100] m"),
    **{name: (0.0, 1.0, "(0, 1)") for name in ("grid_hit", "grid_miss", "grid_clamp_min",
                                                "grid_clamp_max", "grid_threshold")},
}


@dataclass(frozen=True)
class GridParams:
    """The grid's parameters; ``pafart replay --model grid --set name=value`` sets any of them."""

    margin: float = 0.5  # m around the world bounds that the grid covers
    use_ir: bool = True
    grid_resolution: float = 0.05
    grid_hit: float = 0.7
    grid_miss: float = 0.4
    grid_clamp_min: float = 0.12
    grid_clamp_max: float = 0.97
    grid_threshold: float = 0.5
    grid_clear_no_return: bool = False

    def __post_init__(self) -> None:
        check_ranges(self, PARAMETER_RANGES)
        if self.grid_clamp_min >= self.grid_clamp_max:  # else every cell sits at one clamp
            raise ConfigError(f"parameters grid_clamp_min = {self.grid_clamp_min!r} and "
                              f"grid_clamp_max = {self.grid_clamp_max!r}: the lower clamp must "
                              "be below the upper")


class GridModel:
    """The grid as a :class:`~pafart_tools.models.MapModel`: occupied cells merged into boxes."""

    def __init__(self, bounds, params: GridParams | None = None, *,
                 laser_mount: Pose2D = Pose2D(0.0, 0.0, 0.0),  # noqa: B008 - immutable
                 ir_mount: Pose2D = Pose2D(0.0, 0.0, 0.0)) -> None:  # noqa: B008
        self.params = params or GridParams()
        self.bounds = tuple(float(v) for v in bounds)
        self.laser_mount, self.ir_mount = laser_mount, ir_mount
        self.points_learned = 0
        self.points_dropped = 0
        self._grid = _Grid(self.bounds, self.params)

    @property
    def n_categories(self) -> int:
        return self._grid.n_occupied()

    @property
    def model_bytes(self) -> int:
        """One float32 log-odds per cell."""
        return self._grid.logodds.size * 4

    def rects(self) -> np.ndarray:
        return self._grid.rects()

    def update(self, step: Step, pose: Pose2D) -> list[MapEvent]:
        if step.laser is not None:
            self.points_learned += self._grid.insert(step.laser,
                                                     sensor_pose(pose, self.laser_mount))
        if step.ir is not None and self.params.use_ir:
            self.points_learned += self._grid.insert(step.ir, sensor_pose(pose, self.ir_mount))
        return []


def grid(bounds, settings: Mapping[str, Any], laser_mount: Pose2D) -> GridModel:
    """Log-odds occupancy grid with ray-trace clearing (OctoMap's defaults)."""
    return GridModel(bounds, apply_settings(GridParams(), settings), laser_mount=laser_mount)


grid.parameters = {name: getattr(GridParams(), name) for name in GridParams.__dataclass_fields__}
grid.ranges = {name: text for name, (_, _, text) in PARAMETER_RANGES.items()}



def _logit(p: float) -> float:
    return math.log(p / (1.0 - p))


class _Grid:
    """OctoMap-style log-odds grid: per scan, every cell a beam crosses gets one miss and every
    end cell one hit (a hit wins over a miss in the same scan), clamped."""

    def __init__(self, bounds: tuple[float, float, float, float], params: GridParams) -> None:
        p = params
        self.res = p.grid_resolution
        x0, y0, x1, y1 = bounds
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
