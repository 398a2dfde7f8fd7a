"""The learned map as an occupancy grid, the form a robot stack reads (nav2, map_server, RViz).

Cells of ``resolution`` metres over the world bounds, row 0 at the bottom (y min), as
``nav_msgs/OccupancyGrid`` lays them out: 100 where a map box covers the cell (box interiors
occupied), 0 where a beam with a return has crossed the cell on its way to the surface it hit
(observed free), −1 (unknown) elsewhere. A box covers the cells from the one holding its lower
corner to the one holding its upper corner, so a box thinner than a cell still marks one.
``map_server_pair`` writes the grid as nav2's map_server reads it (a YAML and a PGM).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import njit

from .errors import ConfigError
from .geometry import box_slot, box_table_size
from .types import Pose2D, Scan

__all__ = ["DEFAULT_RESOLUTION", "MAX_CELLS", "MAX_RESOLUTION", "MIN_RESOLUTION", "FreeSpace",
           "GridGeometry", "box_cells", "changed_cells", "default_geometry", "grid_geometry",
           "map_server_yaml", "occupancy", "pgm"]

DEFAULT_RESOLUTION = 0.05
MIN_RESOLUTION, MAX_RESOLUTION = 0.001, 100.0
MAX_CELLS = 16_000_000  # 16 MB per snapshot: a 200 m × 200 m building at 0.05 m
OCCUPIED, FREE, UNKNOWN = 100, 0, -1
# FreeSpace.grid recomputes the tiles of 2**_TILE_SHIFT cells a side where a cell was freed or
# a box came or went since the last call
_TILE_SHIFT = 3


class GridGeometry:
    """Where the cells are: origin (x0, y0) of cell (0, 0)'s lower-left corner, cell size,
    width (columns, x) and height (rows, y)."""

    def __init__(self, x0: float, y0: float, resolution: float, width: int, height: int):
        self.x0, self.y0, self.resolution = float(x0), float(y0), float(resolution)
        self.width, self.height = int(width), int(height)

    @property
    def shape(self) -> tuple[int, int]:
        return self.height, self.width


def _shape(bounds, resolution: float) -> tuple[int, int]:
    """(width, height) in cells of ``resolution`` metres over ``bounds``."""
    x0, y0, x1, y1 = (float(v) for v in bounds)
    return (max(1, math.ceil((x1 - x0) / resolution)),
            max(1, math.ceil((y1 - y0) / resolution)))


def grid_geometry(bounds, resolution: float = DEFAULT_RESOLUTION) -> GridGeometry:
    """The grid over ``bounds`` (x0, y0, x1, y1); a resolution that gives more than
    ``MAX_CELLS`` cells is refused with the finest one allowed."""
    x0, y0, x1, y1 = (float(v) for v in bounds)
    if not (math.isfinite(resolution) and MIN_RESOLUTION <= resolution <= MAX_RESOLUTION):
        raise ConfigError(f"grid resolution must lie in [{MIN_RESOLUTION:g}, "
                          f"{MAX_RESOLUTION:g}] m, got {resolution}")
    width, height = _shape(bounds, resolution)
    if width * height > MAX_CELLS:
        finest = math.ceil(math.sqrt((x1 - x0) * (y1 - y0) / MAX_CELLS) * 1000) / 1000
        raise ConfigError(f"grid resolution {resolution} m gives {width} × {height} cells over "
                          f"this world; at most {MAX_CELLS:,} (use {finest} m or coarser)")
    return GridGeometry(x0, y0, resolution, width, height)


def default_geometry(bounds) -> GridGeometry | None:
    """``DEFAULT_RESOLUTION`` cells, doubled until the grid has at most ``MAX_CELLS``; None
    for a world too large even for ``MAX_RESOLUTION`` cells (no grid then)."""
    resolution = DEFAULT_RESOLUTION
    while math.prod(_shape(bounds, resolution)) > MAX_CELLS:
        resolution *= 2
        if resolution > MAX_RESOLUTION:
            return None
    return grid_geometry(bounds, resolution)


@njit(cache=True, inline="always")
def _trace(free, x0, y0, res, sx, sy, ex, ey):  # pragma: no cover - numba
    """Mark the cells the segment (sx, sy) → (ex, ey) crosses before the one holding its end
    (Amanatides & Woo's traversal), inside the grid."""
    height, width = free.shape
    fx, fy = (sx - x0) / res, (sy - y0) / res
    tx, ty = (ex - x0) / res, (ey - y0) / res
    i, j = math.floor(fx), math.floor(fy)
    end_i, end_j = math.floor(tx), math.floor(ty)
    dx, dy = tx - fx, ty - fy
    step_i = 1 if dx > 0 else -1
    step_j = 1 if dy > 0 else -1
    t_x = ((i + (1 if dx > 0 else 0)) - fx) / dx if dx != 0 else np.inf
    t_y = ((j + (1 if dy > 0 else 0)) - fy) / dy if dy != 0 else np.inf
    d_x = abs(1.0 / dx) if dx != 0 else np.inf
    d_y = abs(1.0 / dy) if dy != 0 else np.inf
    for _ in range(abs(end_i - i) + abs(end_j - j)):
        if 0 <= i < width and 0 <= j < height:
            free[j, i] = True
        if t_x < t_y:
            i += step_i
            t_x += d_x
        else:
            j += step_j
            t_y += d_y


@njit(cache=True)
def _trace_beams(free, x0, y0, res, sx, sy, ex, ey):  # pragma: no cover - numba
    for k in range(ex.shape[0]):
        _trace(free, x0, y0, res, sx, sy, ex[k], ey[k])


@njit(cache=True)
def _trace_scan(free, x0, y0, res, sx, sy, theta, angles, ranges, range_min, range_max
                ):  # pragma: no cover - numba
    """Every beam of a scan that returned, from the sensor at (sx, sy, theta)."""
    for k in range(ranges.shape[0]):
        r = ranges[k]
        if np.isfinite(r) and range_min <= r <= range_max:
            a = theta + angles[k]
            _trace(free, x0, y0, res, sx, sy, sx + r * np.cos(a), sy + r * np.sin(a))


@njit(cache=True)
def _tiles(shape):  # pragma: no cover - numba
    """A tile mask for a grid of ``shape``: every tile to be computed."""
    return np.ones(((shape[0] >> _TILE_SHIFT) + 1, (shape[1] >> _TILE_SHIFT) + 1),
                   dtype=np.bool_)


class FreeSpace:
    """The cells observed free so far (``free``: crossed by a beam that returned; written by
    ``observe`` only), and the occupancy grid they make with a map's boxes, kept from one call
    of ``grid`` to the next."""

    def __init__(self, geometry: GridGeometry) -> None:
        self.geometry = geometry
        self.free = np.zeros(geometry.shape, dtype=np.bool_)
        self._stale = _tiles(geometry.shape)  # tiles grid() must recompute
        self._seen = self.free.copy()  # free as the last grid() saw it
        self._low, self._high = math.inf, -math.inf  # rows (as floats) scans reached since
        self._grid = np.full(geometry.shape, UNKNOWN, dtype=np.int8)
        self._cover = np.zeros(geometry.shape, dtype=np.int32)  # boxes covering each cell
        self._ranges = np.empty((0, 4), dtype=np.uint64)  # their cells, at the last grid()

    def observe(self, scan: Scan, sensor: Pose2D) -> None:
        g = self.geometry
        _trace_scan(self.free, g.x0, g.y0, g.resolution, float(sensor.x), float(sensor.y),
                    float(sensor.theta), scan.angles_rad, scan.ranges_m,
                    float(scan.range_min), float(scan.range_max))
        # Its beams end within range_max of the sensor. Why rows, not a mark per cell freed:
        # a tile mask passed to the tracer made it 16 us per scan slower (70 against 56 on
        # the Intel lab), where comparing these rows at grid() costs a few us per evaluation.
        row, reach = (sensor.y - g.y0) / g.resolution, scan.range_max / g.resolution + 1.0
        if not (math.isfinite(row) and math.isfinite(reach)):
            self._low, self._high = -math.inf, math.inf  # every row, until grid()
        if row - reach < self._low:
            self._low = row - reach
        if row + reach > self._high:
            self._high = row + reach

    def grid(self, rects: np.ndarray) -> np.ndarray:
        """``occupancy(rects, geometry, free)``, read-only (the next call changes it): only
        the tiles where a cell turned free or a box came or went since the last call are
        recomputed. Why: building the whole grid at every evaluation was 0.8 ms of the Intel
        lab's 620k cells, nearly once per scan there."""
        g = self.geometry
        if not self._low > self._high:  # the tiles holding cells freed since
            low, high = 0, g.height - 1
            if math.isfinite(self._low) and math.isfinite(self._high):
                low = min(max(math.floor(self._low), 0), g.height)
                high = min(max(math.floor(self._high), -1), g.height - 1)
            freed = changed_cells(self.free.reshape(-1), self._seen.reshape(-1),
                                  low * g.width, max(high + 1, low) * g.width)
            self._seen.reshape(-1)[freed] = True
            self._stale[(freed // g.width) >> _TILE_SHIFT, (freed % g.width) >> _TILE_SHIFT] = True
            self._low, self._high = math.inf, -math.inf
        ranges = _cell_ranges(np.ascontiguousarray(rects, dtype=np.float64).reshape(-1, 4),
                              g.x0, g.y0, g.resolution, g.width, g.height)
        _refresh(self._grid, self._cover, self.free, self._stale, self._ranges, ranges)
        self._ranges = ranges
        view = self._grid.view()
        view.flags.writeable = False
        return view


def changed_cells(a: np.ndarray, b: np.ndarray, start: int = 0, stop: int | None = None
                  ) -> np.ndarray:
    """The indices in [start, stop) where the flat arrays ``a`` and ``b`` (a byte a cell:
    grids, masks) differ. Compared eight cells at a time by numpy, cell by cell only in the
    words that differ: two Intel lab grids (620k cells, 1.2 MB read from memory, which is
    the cost) in 0.28 ms, where a kernel cell by cell took 0.8 and one word by word 0.5."""
    stop = a.shape[0] if stop is None else stop
    tail = start + (stop - start) // 8 * 8
    words = np.flatnonzero(a[start:tail].view(np.uint64) != b[start:tail].view(np.uint64))
    return _cells_in_words(a, b, words, start, tail, stop)


@njit(cache=True)
def _cells_in_words(a, b, words, start, tail, stop):  # pragma: no cover - numba
    out = np.empty(8 * words.shape[0] + stop - tail, dtype=np.int64)
    n = 0
    for k in words:
        for c in range(start + 8 * k, start + 8 * k + 8):
            out[n] = c
            n += a[c] != b[c]
    for c in range(tail, stop):
        out[n] = c
        n += a[c] != b[c]
    return out[:n]


@njit(cache=True)
def _cell_ranges(rects, x0, y0, res, width, height):  # pragma: no cover - numba
    """The boxes' first and last cell column and row (lo_i, hi_i, lo_j, hi_j) as uint64 rows,
    for the boxes that meet the grid."""
    out = np.empty((rects.shape[0], 4), dtype=np.uint64)
    count = 0
    for b in range(rects.shape[0]):
        lo_i, hi_i = np.floor((rects[b, 0] - x0) / res), np.floor((rects[b, 2] - x0) / res)
        lo_j, hi_j = np.floor((rects[b, 1] - y0) / res), np.floor((rects[b, 3] - y0) / res)
        if hi_i >= 0 and lo_i < width and hi_j >= 0 and lo_j < height:
            out[count, 0] = np.uint64(min(max(lo_i, 0.0), width - 1.0))
            out[count, 1] = np.uint64(min(max(hi_i, 0.0), width - 1.0))
            out[count, 2] = np.uint64(min(max(lo_j, 0.0), height - 1.0))
            out[count, 3] = np.uint64(min(max(hi_j, 0.0), height - 1.0))
            count += 1
    return out[:count]


@njit(cache=True, inline="always")
def _add_cover(cover, stale, cells, r, by):  # pragma: no cover - numba
    lo_i, hi_i, lo_j, hi_j = int(cells[r, 0]), int(cells[r, 1]), int(cells[r, 2]), int(cells[r, 3])
    cover[lo_j:hi_j + 1, lo_i:hi_i + 1] += by
    stale[lo_j >> _TILE_SHIFT:(hi_j >> _TILE_SHIFT) + 1,
          lo_i >> _TILE_SHIFT:(hi_i >> _TILE_SHIFT) + 1] = True


@njit(cache=True)
def _refresh(grid, cover, free, stale, before, after):  # pragma: no cover - numba
    """The boxes' cells that went (rows of ``before`` not in ``after``, as multisets) leave
    ``cover``, the new ones join it, and the stale tiles of ``grid`` are recomputed."""
    table = np.full(box_table_size(before.shape[0]), -1, dtype=np.int64)
    left = np.zeros(table.shape[0], dtype=np.int64)  # rows of the slot's value not matched
    for r in range(before.shape[0]):
        i = box_slot(table, before, before, r)
        table[i] = r
        left[i] += 1
    for r in range(after.shape[0]):
        i = box_slot(table, before, after, r)
        if left[i] > 0:
            left[i] -= 1
        else:
            _add_cover(cover, stale, after, r, 1)
    for i in range(table.shape[0]):
        for _ in range(left[i]):
            _add_cover(cover, stale, before, table[i], -1)
    height, width = grid.shape
    tile = 1 << _TILE_SHIFT
    for ti in range(stale.shape[0]):
        for tj in range(stale.shape[1]):
            if stale[ti, tj]:
                stale[ti, tj] = False
                for i in range(ti * tile, min((ti + 1) * tile, height)):
                    for j in range(tj * tile, min((tj + 1) * tile, width)):
                        grid[i, j] = OCCUPIED if cover[i, j] > 0 else \
                            FREE if free[i, j] else UNKNOWN


def _box_ranges(rects: np.ndarray, g: GridGeometry) -> tuple[np.ndarray, ...]:
    """Each box's first and last cell column and row, for the boxes that meet the grid."""
    ranges = _cell_ranges(np.ascontiguousarray(rects, dtype=np.float64).reshape(-1, 4),
                          g.x0, g.y0, g.resolution, g.width, g.height).astype(np.intp)
    return ranges[:, 0], ranges[:, 1], ranges[:, 2], ranges[:, 3]


@njit(cache=True)
def _paint(cells, value, lo_i, hi_i, lo_j, hi_j):  # pragma: no cover - numba
    for k in range(lo_i.shape[0]):
        cells[lo_j[k]:hi_j[k] + 1, lo_i[k]:hi_i[k] + 1] = value


def box_cells(rects: np.ndarray, geometry: GridGeometry) -> np.ndarray:
    """A (height, width) mask of the cells that the boxes cover."""
    mask = np.zeros(geometry.shape, dtype=np.bool_)
    _paint(mask, True, *_box_ranges(rects, geometry))
    return mask


def occupancy(rects: np.ndarray, geometry: GridGeometry,
              free: np.ndarray | None = None) -> np.ndarray:
    """The occupancy grid of ``rects`` with ``free`` (a mask of observed-free cells)."""
    if free is None:
        out = np.full(geometry.shape, UNKNOWN, dtype=np.int8)
    else:
        # UNKNOWN + (FREE - UNKNOWN)·free in int8: np.where of two scalars took 5 ms on the
        # Intel lab's 620k cells (every evaluation), this 0.06 ms
        free = np.asarray(free, dtype=np.bool_)
        out = free.view(np.int8) * np.int8(FREE - UNKNOWN) + np.int8(UNKNOWN)
    _paint(out, np.int8(OCCUPIED), *_box_ranges(rects, geometry))
    return out


# map_server's trinary convention: occupied black, free white, unknown grey
_PIXEL = {OCCUPIED: 0, FREE: 254, UNKNOWN: 205}


def pgm(grid: np.ndarray) -> bytes:
    """A binary PGM (P5) of an occupancy grid, top row first (the image's y axis points down)."""
    pixels = np.full(grid.shape, _PIXEL[UNKNOWN], dtype=np.uint8)
    pixels[grid == OCCUPIED] = _PIXEL[OCCUPIED]
    pixels[grid == FREE] = _PIXEL[FREE]
    height, width = grid.shape
    return f"P5\n{width} {height}\n255\n".encode() + np.flipud(pixels).tobytes()


def map_server_yaml(image: str | Path, geometry: GridGeometry) -> str:
    """The YAML nav2's map_server loads beside the PGM (trinary mode, origin the lower-left
    corner of the image)."""
    return (f"image: {Path(image).name}\nmode: trinary\nresolution: {geometry.resolution!r}\n"
            f"origin: [{geometry.x0!r}, {geometry.y0!r}, 0.0]\nnegate: 0\n"
            "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
