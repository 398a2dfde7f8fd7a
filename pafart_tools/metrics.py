"""Map-quality metrics (``docs/metrics.md``), computed exactly.

F is the model's occupied region (FAR boxes or occupied cells), O the true obstacles with the
world's boundary walls. Areas are exact areas of unions of boxes, computed by a sweep in numba
(shapely gives the same numbers, 1000 times slower: it is the tests' reference); distances
are exact point/box and box/box distances.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .geometry import box_slot, box_table_size, boxes_within, ray_box_entry
from .metric_table import GROUND_TRUTH_METRICS
from .types import Pose2D, Scan, WorldUpdate

__all__ = [
    "GROUND_TRUTH_METRICS",
    "GroundTruth",
    "LabelsExhausted",
    "beam_metrics",
    "false_occupied_area",
    "map_metrics",
    "phantom_count",
    "point_box_distances",
    "points_near_boxes",
]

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


@njit(cache=True, inline="always")
def _near_box(px, py, x0, y0, x1, y1, tol):
    """The exact test: the box lies within ``tol`` of the point."""
    dx = max(x0 - px, 0.0, px - x1)
    dy = max(y0 - py, 0.0, py - y1)
    return dx * dx + dy * dy <= tol * tol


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
            if _near_box(px, py, boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3], tol):
                out[p] = True
                break
    return out


@njit(cache=True)
def _covered_minus_area(cover, minus, clip):
    """area((∪cover ∩ clip) \\ ∪minus), exactly, by a sweep line over x.

    Between consecutive box edges in x the unions are constant in y: the slab adds its width
    times the length of (∪ active cover intervals) \\ (∪ active minus intervals), both kept
    sorted by their lower ends. No sampling: the result equals the polygon area up to
    floating-point rounding (``tests/test_replay.py`` checks it against shapely).
    """
    boxes = np.empty((cover.shape[0] + minus.shape[0], 4))
    kind = np.empty(boxes.shape[0], dtype=np.int64)  # 0 cover, 1 minus
    n = 0
    for group, count, k in ((cover, cover.shape[0], 0), (minus, minus.shape[0], 1)):
        for b in range(count):
            x0 = min(max(group[b, 0], clip[0]), clip[2])
            x1 = min(max(group[b, 2], clip[0]), clip[2])
            y0 = min(max(group[b, 1], clip[1]), clip[3])
            y1 = min(max(group[b, 3], clip[1]), clip[3])
            if x0 < x1 and y0 < y1:
                boxes[n, 0], boxes[n, 1], boxes[n, 2], boxes[n, 3] = x0, y0, x1, y1
                kind[n] = k
                n += 1
    if n == 0:
        return 0.0
    edges = np.empty(2 * n)
    for b in range(n):
        edges[2 * b], edges[2 * b + 1] = boxes[b, 0], boxes[b, 2]
    order = np.argsort(edges, kind="mergesort")
    active = np.empty((2, n), dtype=np.int64)  # per kind, box ids sorted by y0
    count = np.zeros(2, dtype=np.int64)
    area = 0.0
    e = 0
    while e < 2 * n:
        x = edges[order[e]]
        while e < 2 * n and edges[order[e]] == x:  # every event at this x
            b = order[e] // 2
            k = kind[b]
            if order[e] % 2 == 0:  # enters: insert by y0
                at = count[k]
                while at > 0 and boxes[active[k, at - 1], 1] > boxes[b, 1]:
                    active[k, at] = active[k, at - 1]
                    at -= 1
                active[k, at] = b
                count[k] += 1
            else:  # leaves
                at = 0
                while active[k, at] != b:
                    at += 1
                for q in range(at, count[k] - 1):
                    active[k, q] = active[k, q + 1]
                count[k] -= 1
            e += 1
        if e == 2 * n or count[0] == 0:
            continue
        width = edges[order[e]] - x
        if width > 0:
            area += width * _slab_length(boxes, active[0], count[0], active[1], count[1])
    return area


@njit(cache=True)
def _next_union(boxes, ids, count, start):
    """From the y-intervals of ``ids[start:count]`` (sorted by lower end): the first maximal
    overlapping run as (lo, hi), and where the next run starts; (inf, inf) past the end."""
    if start >= count:
        return np.inf, np.inf, start
    lo, hi = boxes[ids[start], 1], boxes[ids[start], 3]
    start += 1
    while start < count and boxes[ids[start], 1] <= hi:
        hi = max(hi, boxes[ids[start], 3])
        start += 1
    return lo, hi, start


@njit(cache=True)
def _slab_length(boxes, cover, nc, minus, nm):
    """Length of (∪ cover y-intervals) \\ (∪ minus y-intervals); both lists sorted by y0."""
    length = 0.0
    m_lo, m_hi, m = _next_union(boxes, minus, nm, 0)
    lo, hi, c = _next_union(boxes, cover, nc, 0)
    while lo < np.inf:
        y = lo
        while y < hi:  # [y, hi) minus the minus runs
            while m_hi <= y:
                m_lo, m_hi, m = _next_union(boxes, minus, nm, m)
            if m_lo >= hi:
                length += hi - y
                break
            length += max(m_lo - y, 0.0)
            y = m_hi
        lo, hi, c = _next_union(boxes, cover, nc, c)
    return length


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
_LABEL_BITS = 63 - 2 * _CELL_BITS  # what a key leaves above its cell: it stays positive
_LABEL_MAX = (1 << _LABEL_BITS) - 1  # label 0 is the walls'
_EVERY_LABEL = np.ones(1 << _LABEL_BITS, dtype=np.bool_)  # for _decode_keys: every surface


class LabelsExhausted(ValueError):
    """A world update names more distinct obstacle ids than a surface label holds."""


class GroundTruth:
    """The true world over time and the obstacle surface points the laser has observed.

    Observed points are kept as unique cells of a ``quantum`` lattice tagged with the surface
    they lie on, so memory is bounded by the obstacles' perimeters, not by the log's length.
    A cell key packs the surface label (15 bits) and the cell's x and y (24 bits each, counted
    from ``_cell_base``, 2²³ cells short of the world's centre, so that a world far from the
    origin, in UTM coordinates say, is held as exactly as one at it); keys live in an
    open-addressing hash set filled by the numba kernel that computes them, beside the dense
    list of distinct keys in the order they were first seen.
    """

    def __init__(self, bounds, tol: float = 0.05, quantum: float = 0.01) -> None:
        self.bounds = tuple(float(v) for v in bounds)
        self.tol, self.quantum = float(tol), float(quantum)
        x0, y0, x1, y1 = self.bounds
        if max(x1 - x0, y1 - y0) / self.quantum >= _CELL_OFFSET:
            raise ValueError(f"world bounds {list(self.bounds)} span more than the "
                             f"{(_CELL_OFFSET - 1) * self.quantum:.0f} m that surface cells of "
                             f"{self.quantum:g} m hold")
        centre = ((x0 + x1) / 2, (y0 + y1) / 2)
        if max(abs(c) for c in centre) / self.quantum >= 2.0**52:
            raise ValueError(f"world bounds {list(self.bounds)} lie too far from the origin "
                             f"for surface cells of {self.quantum:g} m")
        self._cell_base = np.array([round(c / self.quantum) - _CELL_OFFSET for c in centre],
                                   dtype=np.int64)
        self.present: dict[str, tuple] = {}
        self.removed: dict[str, tuple] = {}
        self._boxes = np.empty((0, 4))
        # obstacle id -> its surface label; label 0 is the walls', outside the ids' namespace
        self._labels: dict[str, int] = {}
        self._box_labels = np.zeros(0, dtype=np.int64)
        self._table = np.full(1 << 12, _EMPTY, dtype=np.int64)
        self._keys = np.empty(1 << 11, dtype=np.int64)
        self._n_keys = 0
        self._near = _Nearness(self.bounds, self.tol, self.quantum, self._cell_base)

    def apply(self, update: WorldUpdate) -> None:
        """Add and remove the update's obstacles; refused, changing nothing, if its new ids
        would need more surface labels than a key holds."""
        if len(self._labels) + sum(oid not in self._labels for oid in update.added) > _LABEL_MAX:
            raise LabelsExhausted(f"more than {_LABEL_MAX} distinct obstacle ids: a surface "
                                  f"label has {_LABEL_BITS} bits")
        for oid in update.removed:
            if oid in self.present:
                self.removed[oid] = self.present.pop(oid)
        for oid, rect in update.added.items():
            self.present[oid] = tuple(rect)
            self.removed.pop(oid, None)
            if oid in self._labels:  # an id used again is a new object: forget the old one
                keys = self._keys[: self._n_keys]
                self._rebuild(keys[(keys >> 2 * _CELL_BITS) != self._labels[oid]])
                self._near = _Nearness(self.bounds, self.tol, self.quantum,
                                       self._cell_base)  # its points are gone
            self._labels.setdefault(oid, len(self._labels) + 1)
        self._boxes = np.array(list(self.present.values()), dtype=np.float64).reshape(-1, 4)
        self._box_labels = np.array([self._labels[o] for o in self.present], dtype=np.int64)

    def boxes(self) -> np.ndarray:
        return self._boxes

    def observe(self, scan: Scan, sensor: Pose2D) -> None:
        """File each return (seen from the true sensor pose) under the surface it lies on."""
        scan = scan.counter_clockwise()
        beams = len(scan.ranges_m)
        if 2 * (self._n_keys + beams) > len(self._table):  # keys hold half the table's slots
            self._rebuild(self._keys[: self._n_keys], 2 * (self._n_keys + beams))
        self._n_keys = _observe_keys(
            np.ascontiguousarray(scan.ranges_m, dtype=np.float64), scan.angle_min,
            scan.angle_increment, scan.range_min, scan.range_max, sensor.x, sensor.y,
            sensor.theta, self._boxes, self._box_labels, np.array(self.bounds), self.tol,
            self.quantum, self._cell_base, self._table, self._keys, self._n_keys)

    def _rebuild(self, keys: np.ndarray, at_least: int = 0) -> None:
        size = 1 << 12
        while size < max(2 * len(keys), at_least):
            size *= 2
        self._table = np.full(size, _EMPTY, dtype=np.int64)
        self._keys = np.empty(size // 2, dtype=np.int64)
        self._n_keys = _insert_keys(keys, self._table, self._keys, 0)

    def surface_points(self, which: str) -> np.ndarray:
        """Observed points of obstacles that still exist (with the walls), or of removed ones."""
        return _decode_keys(self._keys[: self._n_keys], self._wanted(which), self.quantum,
                            self._cell_base)

    def _wanted(self, which: str) -> np.ndarray:
        if which not in ("present", "removed"):
            raise ValueError(f"which must be 'present' or 'removed', got {which!r}")
        wanted = np.zeros(len(self._labels) + 1, dtype=np.bool_)
        wanted[0] = which == "present"  # the walls never go
        names = self.present if which == "present" else self.removed
        wanted[[self._labels[n] for n in names]] = True
        return wanted

    def near_map(self, fars: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For ``surface_points("present")`` and ``surface_points("removed")``, whether each
        point lies within tol of a box of ``fars``: ``points_near_boxes`` of them, worked out
        from the last call's answer (only the points new since, and those near boxes that
        changed, are tested again), so an evaluation costs what changed, not every point."""
        keys = self._keys[: self._n_keys]
        near = self._near.update(keys, fars)
        return (_flags_of(keys, near, self._wanted("present")),
                _flags_of(keys, near, self._wanted("removed")))


@njit(cache=True)
def _flags_of(keys, flags, wanted):
    """The flags of the keys whose surface is wanted, in order (as ``_decode_keys`` picks)."""
    count = 0
    for k in range(keys.shape[0]):
        count += wanted[keys[k] >> 2 * _CELL_BITS]
    out = np.empty(count, dtype=np.bool_)
    i = 0
    for k in range(keys.shape[0]):
        if wanted[keys[k] >> 2 * _CELL_BITS]:
            out[i] = flags[k]
            i += 1
    return out


_EMPTY = -1


@njit(cache=True)
def _slot(key, mask):
    h = key ^ (key >> 29)
    h *= -4658895280553007687  # 0xBF58476D1CE4E5B9 as int64: splitmix64's mixer
    h ^= h >> 32
    return h & mask


@njit(cache=True)
def _insert(key, table, keys, n):
    """Add ``key`` to the set; a new key is appended to ``keys``. Returns the new count."""
    mask = table.shape[0] - 1
    i = _slot(key, mask)
    while table[i] != _EMPTY:
        if table[i] == key:
            return n
        i = (i + 1) & mask
    table[i] = key
    keys[n] = key
    return n + 1


@njit(cache=True)
def _insert_keys(new, table, keys, n):
    for k in range(new.shape[0]):
        n = _insert(new[k], table, keys, n)
    return n


@njit(cache=True)
def _decode_keys(keys, wanted, quantum, base):
    count = 0
    for k in range(keys.shape[0]):
        count += wanted[keys[k] >> 2 * _CELL_BITS]
    out = np.empty((count, 2))
    i = 0
    for k in range(keys.shape[0]):
        if wanted[keys[k] >> 2 * _CELL_BITS]:
            out[i, 0] = (((keys[k] >> _CELL_BITS) & _CELL_MASK) + base[0]) * quantum
            out[i, 1] = ((keys[k] & _CELL_MASK) + base[1]) * quantum
            i += 1
    return out


@njit(cache=True)
def _observe_keys(ranges, angle_min, increment, range_min, range_max, sx, sy, stheta, boxes,
                  labels, bounds, tol, quantum, base, table, keys, n):
    for k in range(ranges.shape[0]):
        r = ranges[k]
        if not (np.isfinite(r) and range_min <= r <= range_max):  # below: no measurement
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
            cx, cy = np.round(px / quantum) - base[0], np.round(py / quantum) - base[1]
            if 0 <= cx <= _CELL_MASK and 0 <= cy <= _CELL_MASK:  # else off the lattice
                n = _insert((label << (2 * _CELL_BITS)) | (int(cx) << _CELL_BITS) | int(cy),
                            table, keys, n)
    return n


class _Nearness:
    """Which points of a list that only grows at its end lie within tol of a map's boxes,
    from one map to the next. A point near some box before is still near unless every box
    near it went: only the points near a box that went are tested again against the whole
    map; a point near none before is near now only if a new box is; new points are tested
    against the whole map. The points near a changed box come from a grid of the points
    (a linked list per cell, appended to as points come), so an update costs the new points
    and the changed boxes' neighbourhoods. Each test is ``points_near_boxes``' exact one:
    the flags are the ones it gives for all the points (tests/test_metrics.py checks it)."""

    def __init__(self, bounds: tuple[float, ...], tol: float, quantum: float,
                 cell_base: np.ndarray) -> None:
        self.tol, self.quantum, self.cell_base = tol, quantum, cell_base
        x0, y0, x1, y1 = bounds
        self.side = max(4 * tol, 0.25, max(x1 - x0, y1 - y0) / 512)
        self.origin = (x0, y0)
        self.shape = (int((x1 - x0) / self.side) + 1, int((y1 - y0) / self.side) + 1)
        self.head = np.full(self.shape[0] * self.shape[1], -1, dtype=np.int64)
        self.next = np.empty(0, dtype=np.int64)  # the point filed before it in its cell
        self.points = np.empty((0, 2))
        self.flags = np.zeros(0, dtype=np.bool_)
        self.boxes = np.empty((0, 4))  # the last map's

    def update(self, keys: np.ndarray, fars: np.ndarray) -> np.ndarray:
        """The flags of all the points (``keys``: the ground truth's list of them) now."""
        tol = self.tol
        fars = np.ascontiguousarray(fars, dtype="<f8").reshape(-1, 4)
        known, n = len(self.flags), len(keys)
        if n > len(self.next):  # room for twice the points, so that appending stays cheap
            grown = np.empty(2 * n, dtype=np.int64)
            grown[:known] = self.next[:known]
            self.next = grown
            self.points = np.concatenate([self.points[:known], np.empty((2 * n - known, 2))])
        self.points[known:n] = _decode_keys(keys[known:], _EVERY_LABEL, self.quantum,
                                            self.cell_base)
        points = self.points[:n]
        grid = (self.origin[0], self.origin[1], self.side, self.shape[0], self.shape[1])
        _file_points(points, known, self.head, self.next, *grid)
        flags = np.empty(n, dtype=np.bool_)
        flags[:known] = self.flags
        gone, new = _box_changes(self.boxes.view(np.uint64), fars.view(np.uint64))
        again, found = _near_changes(points, self.flags, self.head, self.next, *grid,
                                     self.boxes[gone], fars[new], tol)
        flags[again] = points_near_boxes(points[again], fars, tol)
        flags[found] = True
        flags[known:] = points_near_boxes(points[known:], fars, tol)
        self.flags, self.boxes = flags, fars.copy()
        return flags


@njit(cache=True, inline="always")
def _cell_of(v, origin, side, count):
    return min(max(int(np.floor((v - origin) / side)), 0), count - 1)


@njit(cache=True)
def _file_points(points, start, head, nxt, gx, gy, side, nx, ny):
    for p in range(start, points.shape[0]):
        c = _cell_of(points[p, 0], gx, side, nx) * ny + _cell_of(points[p, 1], gy, side, ny)
        nxt[p], head[c] = head[c], p


@njit(cache=True, inline="always")
def _near_any(px, py, boxes, tol):
    for k in range(boxes.shape[0]):
        if _near_box(px, py, boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3], tol):
            return True
    return False


@njit(cache=True)
def _near_changes(points, flags, head, nxt, gx, gy, side, nx, ny, gone, new, tol):
    """Of the points flagged before (``flags``' length), those near a box that went and near
    no new box (to be tested again), and those near a new box that were near none (near
    now)."""
    known = flags.shape[0]
    seen = np.zeros(known, dtype=np.bool_)
    again = np.empty(known, dtype=np.int64)
    found = np.empty(known, dtype=np.int64)
    na = nf = 0
    pad = tol * (1.0 + 1e-6) + 1e-9  # a test that passes by rounding lies within this
    for boxes, was in ((gone, True), (new, False)):
        for k in range(boxes.shape[0]):
            x0, y0, x1, y1 = boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3]
            i0, i1 = _cell_of(x0 - pad, gx, side, nx), _cell_of(x1 + pad, gx, side, nx)
            j0, j1 = _cell_of(y0 - pad, gy, side, ny), _cell_of(y1 + pad, gy, side, ny)
            for i in range(i0, i1 + 1):
                for j in range(j0, j1 + 1):
                    p = head[i * ny + j]
                    while p >= 0:
                        if p < known and not seen[p] and flags[p] == was:
                            px, py = points[p, 0], points[p, 1]
                            if _near_box(px, py, x0, y0, x1, y1, tol):
                                seen[p] = True
                                if not was:
                                    found[nf] = p
                                    nf += 1
                                elif not _near_any(px, py, new, tol):  # else still near
                                    again[na] = p
                                    na += 1
                        p = nxt[p]
    return again[:na], found[:nf]


@njit(cache=True)
def _box_changes(before, now):
    """The rows of ``before`` whose box (to the bit) is not in ``now``, and the rows of
    ``now`` whose box is not in ``before``: a hash set of before's rows, probed by now's."""
    table = np.full(box_table_size(before.shape[0]), -1, dtype=np.int64)
    kept = np.zeros(before.shape[0], dtype=np.bool_)
    first = np.empty(before.shape[0], dtype=np.int64)  # the row equal to it filed first
    new = np.empty(now.shape[0], dtype=np.int64)
    count = 0
    for side in range(2):
        rows = before if side == 0 else now
        for r in range(rows.shape[0]):
            i = box_slot(table, before, rows, r)
            if side == 0:
                if table[i] < 0:
                    table[i] = r
                first[r] = table[i]
            elif table[i] >= 0:
                kept[table[i]] = True
            else:
                new[count] = r
                count += 1
    gone = np.empty(before.shape[0], dtype=np.int64)
    n_gone = 0
    for r in range(before.shape[0]):
        if not kept[first[r]]:
            gone[n_gone] = r
            n_gone += 1
    return gone[:n_gone], new[:count]


def map_metrics(fars: np.ndarray, truth: GroundTruth, gap: float) -> dict[str, float]:
    """The ground-truth metrics for the map F = ``fars`` against ``truth`` now (the points'
    nearness to F worked out from the last call's: ``GroundTruth.near_map``)."""
    fars = np.ascontiguousarray(fars, dtype=np.float64).reshape(-1, 4)
    obstacles = truth.boxes()
    kept, gone = truth.near_map(fars)
    preservation = int(np.count_nonzero(kept)) / len(kept) if len(kept) else float("nan")
    rejection = (len(gone) - int(np.count_nonzero(gone))) / len(gone) if len(gone) \
        else float("nan")
    if np.isnan(rejection):
        f1 = preservation
    elif np.isnan(preservation):  # 2·P·R/(P + R) of no present surface: unknown, not 0
        f1 = float("nan")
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


@njit(cache=True, inline="always")
def _beam_windows(ox, oy, theta, angle_min, inc, n, x0, y0, x1, y1, windows):
    """The beam index ranges [windows[w, 0], windows[w, 1]] (w < the count returned; not yet
    clipped to the scan) whose directions can meet the box: its angular extent from the sensor
    with one beam of slack for rounding, on every turn the scan makes (a turn earlier, for the
    scan's wrap; later ones, for a scan of more than 360°); every beam when the sensor is in
    the box or the scan turns clockwise. ``windows``: ``_window_rows(n, inc)`` rows."""
    two_pi = 2.0 * np.pi
    windows[0, 0], windows[0, 1] = 0, n - 1
    if inc <= 0 or (x0 <= ox <= x1 and y0 <= oy <= y1):
        return 1
    centre = np.arctan2(0.5 * (y0 + y1) - oy, 0.5 * (x0 + x1) - ox)
    lo, hi = np.inf, -np.inf
    for corner in range(4):
        cx = x0 if corner == 0 or corner == 3 else x1
        cy = y0 if corner < 2 else y1
        d = (np.arctan2(cy - oy, cx - ox) - centre + np.pi) % two_pi - np.pi
        lo, hi = min(lo, d), max(hi, d)
    start = (centre + lo - theta - angle_min) % two_pi
    first, last = start / inc - 1.0, (start + hi - lo) / inc + 1.0
    period = two_pi / inc
    count = 0
    for turn in range(-1, windows.shape[0] - 1):
        if first + turn * period > n - 1:
            break
        windows[count, 0] = int(np.floor(first + turn * period))
        windows[count, 1] = int(np.ceil(last + turn * period))
        count += 1
    return count


@njit(cache=True, inline="always")
def _window_rows(n, inc):
    """Rows ``_beam_windows`` may fill: a turn before the scan and each turn it makes."""
    turns = n * inc / (2.0 * np.pi) if inc > 0 else 0.0
    return int(min(turns, n)) + 3


@njit(cache=True)
def _beam_kernel(ox, oy, theta, angle_min, inc, ranges, range_min, range_max, boxes, tol):
    """Per beam k (angle theta + angle_min + k·inc): does its free part cross a box, and is its
    hit (a reading in [range_min, range_max]) within tol of a box. A box matters only to the
    beams whose direction meets it grown by tol, so each box tests the beams of its angular
    windows (every beam when the sensor is in it); a beam in two of a box's windows (across the
    scan's wrap) is tested twice, harmlessly.
    """
    n = ranges.shape[0]
    crossing = np.zeros(n, dtype=np.bool_)
    explained = np.zeros(n, dtype=np.bool_)
    hit = np.zeros(n, dtype=np.bool_)
    dxs, dys = np.empty(n), np.empty(n)
    for k in range(n):
        hit[k] = np.isfinite(ranges[k]) and range_min <= ranges[k] <= range_max
        a = theta + (angle_min + inc * k)
        dxs[k], dys[k] = np.cos(a), np.sin(a)
    windows = np.empty((_window_rows(n, inc), 2), dtype=np.int64)
    longest = 0.0  # a box beyond every hit (and tol) is neither crossed nor near a hit
    for k in range(n):
        if hit[k]:
            longest = max(longest, ranges[k] + tol)
    for b in boxes_within(ox, oy, boxes, longest):
        x0, y0, x1, y1 = boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]
        count = _beam_windows(ox, oy, theta, angle_min, inc, n, x0 - tol, y0 - tol, x1 + tol,
                              y1 + tol, windows)
        for w in range(count):
            for t in range(max(windows[w, 0], 0), min(windows[w, 1], n - 1) + 1):
                r, dx, dy = ranges[t], dxs[t], dys[t]
                if hit[t] and not explained[t] and _near_box(ox + r * dx, oy + r * dy, x0, y0,
                                                             x1, y1, tol):
                    explained[t] = True
                free = r - tol if hit[t] else 0.0  # no-return beams are not judged
                if not crossing[t] and free > 0:
                    crossing[t] = ray_box_entry(ox, oy, dx, dy, x0, y0, x1, y1) < free
    return crossing, explained, hit


@njit(cache=True)
def _free_intrusion_kernel(ox, oy, theta, angle_min, inc, ranges, range_min, range_max, reach,
                           boxes, tol):
    """(length of the beams' free parts inside the union of boxes, total free length).

    A beam's free part is [0, r − tol] for a return r, [0, reach] for a no-return, none for a
    reading below range_min (no measurement). Inside a box
    is its ray interval [t_in, t_out] (slab method, closed boxes; a segment box has none of
    positive length); a beam's intervals are merged so that overlapping boxes count once.
    """
    n = ranges.shape[0]
    lengths = np.empty(n)  # each beam's free part
    for k in range(n):
        r = ranges[k]
        lengths[k] = 0.0 if r < range_min else \
            max(r - tol, 0.0) if np.isfinite(r) and r <= range_max else reach
    longest = lengths.max() if n else 0.0  # a box beyond every free part meets none
    dxs, dys = np.empty(n), np.empty(n)
    for k in range(n):
        a = theta + (angle_min + inc * k)
        dxs[k], dys[k] = np.cos(a), np.sin(a)
    # Each box's ray intervals on the beams of its angular window (as _beam_kernel's), then
    # each beam's merged: the union's parts do not depend on the order the intervals come in.
    beams = np.empty(64, dtype=np.int64)
    spans = np.empty((64, 2))
    seen = np.full(n, -1, dtype=np.int64)  # the last box that tested a beam (windows overlap)
    windows = np.empty((_window_rows(n, inc), 2), dtype=np.int64)
    count = 0
    for b in boxes_within(ox, oy, boxes, max(longest, 0.0)):
        x0, y0, x1, y1 = boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]
        for w in range(_beam_windows(ox, oy, theta, angle_min, inc, n, x0, y0, x1, y1,
                                     windows)):
            for k in range(max(windows[w, 0], 0), min(windows[w, 1], n - 1) + 1):
                if seen[k] == b or lengths[k] <= 0.0:
                    continue
                seen[k] = b
                lo, hi = 0.0, lengths[k]
                for axis in range(2):
                    o, d = (ox, dxs[k]) if axis == 0 else (oy, dys[k])
                    b0, b1 = (x0, x1) if axis == 0 else (y0, y1)
                    if d == 0.0:
                        if o < b0 or o > b1:
                            hi = -1.0
                        continue
                    t0, t1 = (b0 - o) / d, (b1 - o) / d
                    if t0 > t1:
                        t0, t1 = t1, t0
                    lo, hi = max(lo, t0), min(hi, t1)
                if hi > lo:
                    if count == beams.shape[0]:
                        beams = np.concatenate((beams, np.empty(count, dtype=np.int64)))
                        spans = np.concatenate((spans, np.empty((count, 2))))
                    beams[count], spans[count, 0], spans[count, 1] = k, lo, hi
                    count += 1
    inside, total = 0.0, 0.0
    for k in range(n):
        if lengths[k] > 0.0:
            total += lengths[k]
    order = np.argsort(beams[:count], kind="mergesort")
    q = 0
    while q < count:  # beam by beam, in beam order as the sum was always taken
        end_q = q
        while end_q < count and beams[order[end_q]] == beams[order[q]]:
            end_q += 1
        mine = order[q:end_q]
        by_lo = mine[np.argsort(spans[mine, 0])]
        start, end = spans[by_lo[0], 0], spans[by_lo[0], 1]
        for p in range(1, by_lo.shape[0]):
            s0, s1 = spans[by_lo[p], 0], spans[by_lo[p], 1]
            if s0 > end:
                inside += end - start
                start, end = s0, s1
            else:
                end = max(end, s1)
        inside += end - start
        q = end_q
    return inside, total


def beam_metrics(fars: np.ndarray, scan: Scan, sensor: Pose2D, tol: float,
                 reach: float = 8.0) -> dict[str, float]:
    """Ground-truth-free metrics of a scan against the map F = ``fars`` (docs/metrics.md).

    ``beam_contradiction``: beams whose free part (sensor to ``tol`` short of the return)
    crosses F; ``hit_coverage``: returns within ``tol`` of F (no-return beams are left out of
    both); ``free_intrusion``: the share of the beams' free length inside F, no-returns counting
    as free up to ``reach`` (the perceptual range). Readings below ``range_min`` count in none.
    """
    scan = scan.counter_clockwise()
    fars = np.ascontiguousarray(fars, dtype=np.float64).reshape(-1, 4)
    r = np.ascontiguousarray(scan.ranges_m, dtype=np.float64)
    crossing, explained, hit = _beam_kernel(sensor.x, sensor.y, sensor.theta, scan.angle_min,
                                            scan.angle_increment, r, scan.range_min,
                                            scan.range_max, fars, tol)
    usable = hit & (r - tol > 0)
    contradiction = float(crossing[usable].mean()) if usable.any() else float("nan")
    coverage = float(explained[hit].mean()) if hit.any() else float("nan")
    inside, total = _free_intrusion_kernel(sensor.x, sensor.y, sensor.theta, scan.angle_min,
                                           scan.angle_increment, r, scan.range_min,
                                           scan.range_max, float(reach), fars, tol)
    return {"beam_contradiction": contradiction, "hit_coverage": coverage,
            "free_intrusion": inside / total if total > 0 else float("nan")}
