"""``map.mcap``: the learned map over time, written by ``replay`` and read by the report.

One message per evaluation on ``/map/fars`` (frame ``map``): a MarkerArray of one marker per
box (a TRIANGLE_LIST of two triangles, its corners exact), each box with an id it keeps while
it does not change, holding what changed since the last evaluation (DELETE the boxes that
went, ADD the new ones), with a keyframe (DELETEALL, then every box) once the changes written
since the last keyframe outnumber its boxes :data:`KEYFRAME_AFTER` times: Foxglove draws such
deltas as they come, and the file grows with the changes, not with the map. And the same map
as a ``nav_msgs/OccupancyGrid`` (``occupancy``) the way nav2's costmaps send theirs: whole on
``/map`` at the first evaluation and once the cells updated since outnumber its cells
:data:`KEYFRAME_AFTER` times, and between those, on ``/map_updates``, a
``map_msgs/OccupancyGridUpdate`` for each rectangle of cells that changed (RViz's Map display
applies them; Foxglove draws only the whole grids). This module is the only one that knows
those encodings; read them back with :func:`read_snapshots` and :func:`read_occupancy`.

    from pafart_tools.mapfile import read_snapshots
    for stamp_ns, boxes in read_snapshots("exp2-pafartna/map.mcap").items(): ...
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from numba import njit

from .bundle import json_safe
from .errors import LogError
from .geometry import box_slot, box_table_size
from .inputs import regular_file
from .logio import LogWriter
from .logio import codecs as cdr
from .occupancy import GridGeometry, changed_cells

__all__ = ["GRID_TOPIC", "GRID_UPDATES_TOPIC", "MAP_TOPIC", "METRICS_TOPIC", "BoxIds",
           "MapWriter", "read_occupancy", "read_snapshots", "snapshot_at"]

MAP_TOPIC = "/map/fars"
GRID_TOPIC = "/map"
GRID_UPDATES_TOPIC = "/map_updates"  # nav2's and RViz's name for /map's updates
METRICS_TOPIC = "/map/metrics"  # JSON, one message per evaluation: Foxglove plots them
_TYPE = "visualization_msgs/msg/MarkerArray"
_GRID_TYPE = "nav_msgs/msg/OccupancyGrid"
_GRID_UPDATE_TYPE = "map_msgs/msg/OccupancyGridUpdate"
_COLOUR = (0.85, 0.2, 0.2, 0.6)
_Z = 0.01  # a hair above the floor, so the map draws over a grid at z = 0
# A keyframe once the boxes (cells) written since the last one reach this many times its
# boxes (cells): reading any snapshot then decodes at most that many times the map, and the
# file stays within (1 + 1/KEYFRAME_AFTER) of the changes themselves.
KEYFRAME_AFTER = 4
# Changed cells are sent as the bounding rectangles of touching tiles of this many cells a
# side that hold a change. Intel lab (887 evaluations, 761 × 814 cells; zstd 9): 8 cells took
# 0.32 MB, 16 0.34, 32 0.43, and one rectangle around every change 0.75.
_GRID_TILE = 8
# zstd 9 in 16 MB chunks. Intel lab's boxes and metrics: 0.82 MB at zstd's default level 3,
# 0.62 MB at 9 (0.2 s to compress), 0.59 at 15 (0.7 s); in 4 MB chunks 0.68 MB at 9.
_CHUNK_BYTES = 16 << 20
_ZSTD_LEVEL = 9


class MapWriter:
    """Write snapshots into ``path`` (a partial file until ``close``; ``abort`` removes it)."""

    def __init__(self, path: str | Path) -> None:
        self.writer = LogWriter(Path(path), {"source": "replay"}, compression="zstd",
                                engine="sdk", chunk_size=_CHUNK_BYTES,
                                compression_level=_ZSTD_LEVEL).open()
        self._metrics_channel: int | None = None
        self._stamps: list[int] = []  # of the snapshots, for the metrics written at the end
        self._ids = BoxIds()
        self._changes = 0  # boxes added or deleted since the last keyframe
        self._keyframe_size = -1  # boxes in the last keyframe; -1: none written yet
        self._grid: np.ndarray | None = None  # the grid as the file has it now
        self._grid_at: tuple = ()  # and its geometry
        self._grid_updated = 0  # cells sent on /map_updates since /map's last whole grid

    def snapshot(self, stamp_ns: int, rects: np.ndarray,
                 occupancy: tuple[GridGeometry, np.ndarray] | None = None) -> None:
        """The map's (N, 4) boxes x0, y0, x1, y1 at ``stamp_ns``, and its occupancy grid."""
        self._stamps.append(stamp_ns)
        rects = np.ascontiguousarray(rects, dtype="<f8").reshape(-1, 4)
        ids, added, deleted = self._ids.diff(rects)
        self._changes += len(added) + len(deleted)
        if self._changes > KEYFRAME_AFTER * max(self._keyframe_size, 0) or \
                self._keyframe_size < 0:
            order = np.argsort(ids, kind="stable")
            message = cdr.encode_box_markers(stamp_ns, "map", "fars", ids[order], rects[order],
                                             _COLOUR, _Z, replace=True)
            self._changes, self._keyframe_size = 0, len(rects)
        else:
            message = cdr.encode_box_markers(stamp_ns, "map", "fars", ids[added], rects[added],
                                             _COLOUR, _Z, deleted=deleted)
        self.writer.write_raw(MAP_TOPIC, _TYPE, stamp_ns, message)
        if occupancy is not None:
            self._write_grid(stamp_ns, *occupancy)

    def _write_grid(self, stamp_ns: int, g: GridGeometry, grid: np.ndarray) -> None:
        """The grid whole (a keyframe), or the rectangles that changed since the last one."""
        grid = np.ascontiguousarray(grid, dtype=np.int8)
        at = (g.x0, g.y0, g.resolution, grid.shape)
        rects = None
        if self._grid is not None and at == self._grid_at:
            rects = _changed_rects(self._grid, grid, _GRID_TILE)
            self._grid_updated += int((rects[:, 2] * rects[:, 3]).sum())
        if rects is None or self._grid_updated > KEYFRAME_AFTER * grid.size:
            self.writer.write_raw(GRID_TOPIC, _GRID_TYPE, stamp_ns, cdr.encode_occupancy_grid(
                stamp_ns, "map", g.resolution, (g.x0, g.y0), grid))
            self._grid_updated = 0
            self._grid, self._grid_at = grid.copy(), at
            return
        for x, y, width, height in rects.tolist():
            cells = grid[y:y + height, x:x + width]
            self.writer.write_raw(GRID_UPDATES_TOPIC, _GRID_UPDATE_TYPE, stamp_ns,
                                  cdr.encode_occupancy_grid_update(stamp_ns, "map", x, y, cells))
            self._grid[y:y + height, x:x + width] = cells

    def metrics(self, rows: list[dict]) -> None:
        """The evaluation rows (``t`` in seconds, metric values), one per snapshot in order, as
        JSON messages with a JSON schema at their snapshots' stamps; a missing value is null."""
        if len(rows) != len(self._stamps):
            raise ValueError(f"{len(rows)} metric rows for {len(self._stamps)} snapshots")
        writer = self.writer.mcap_writer
        if self._metrics_channel is None:
            fields = sorted({k for row in rows for k, v in row.items()
                             if isinstance(v, int | float) and not isinstance(v, bool)})
            schema = {"type": "object", "title": "pafart evaluation", "properties": {
                k: {"type": ["number", "null"]} for k in fields} | {"event": {"type": "string"}}}
            sid = writer.register_schema("pafart.Evaluation", "jsonschema",
                                         json.dumps(schema).encode())
            self._metrics_channel = writer.register_channel(METRICS_TOPIC, "json", sid)
        for k, (stamp, row) in enumerate(zip(self._stamps, rows, strict=True)):
            writer.add_message(self._metrics_channel, stamp, json.dumps(json_safe(row)).encode(),
                               stamp, k)

    def close(self) -> None:
        self.writer.close()

    def abort(self) -> None:
        self.writer.abort()


class BoxIds:
    """The marker id of each box from one snapshot to the next: a box that is still there,
    to the bit, keeps its id (of several equal boxes, the first now takes the id of the last
    before); a new box takes the smallest id deleted before, else the next unused one."""

    def __init__(self) -> None:
        self._keys = np.empty((0, 4), dtype=np.uint64)  # the last snapshot's boxes, as bits
        self._ids = np.empty(0, dtype=np.int64)  # and their ids
        self._free = np.empty(0, dtype=np.int64)  # ids of deleted boxes, ascending
        self._next_id = 0

    def diff(self, rects: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Each box's id, the rows that are new, and the ids of the boxes that went (in the
        order of the boxes before: by the first row of their value, then by row)."""
        keys = np.ascontiguousarray(rects, dtype="<f8").reshape(-1, 4).view(np.uint64).copy()
        ids, added, deleted, self._free, self._next_id = _box_ids(
            self._keys, self._ids, keys, self._free, self._next_id)
        self._keys, self._ids = keys, ids
        return ids, added, deleted


@njit(cache=True)
def _box_ids(before, before_ids, keys, free, next_id):
    """``BoxIds.diff`` in one kernel: each value's rows before as a stack (a hash table of
    the values, to the bit), popped by the rows now that have it; what is left was deleted.
    Per snapshot of N boxes, 5 changed, against the same rules with a Python dict
    (tests/test_mapfile.py's reference): 20 against 136 µs at N = 130, 0.08 against 1.5 ms
    at 1,300, 1.0 against 34 ms at 13,000 (numba's typed dict took 1.2 ms at the Intel lab's
    2,000 boxes, a seventh of its replay)."""
    m, n = before.shape[0], keys.shape[0]
    value = np.full(box_table_size(m), -1, dtype=np.int64)  # a row holding the slot's value
    top = np.full(value.shape[0], -1, dtype=np.int64)  # the value's last row not taken
    below = np.empty(m, dtype=np.int64)
    first_row = np.empty(m, dtype=np.int64)  # the first row of each row's value
    for r in range(m):
        i = box_slot(value, before, before, r)
        if value[i] < 0:
            value[i] = r
        below[r], top[i], first_row[r] = top[i], r, value[i]
    taken = np.zeros(m, dtype=np.bool_)
    ids = np.empty(n, dtype=np.int64)
    added = np.empty(n, dtype=np.int64)
    count = 0
    for r in range(n):
        i = box_slot(value, before, keys, r)
        t = top[i]  # -1 for an empty slot, and for a value whose rows are all taken
        if t >= 0:
            ids[r], taken[t], top[i] = before_ids[t], True, below[t]
        else:
            added[count] = r
            count += 1
    reused = min(count, free.shape[0])
    for q in range(count):
        ids[added[q]] = free[q] if q < reused else next_id + q - reused
    gone = np.flatnonzero(~taken)
    gone = gone[np.argsort(first_row[gone] * m + gone)]
    deleted = before_ids[gone]
    rest = np.sort(np.concatenate((free[reused:], deleted)))
    return ids, added[:count], deleted, rest, next_id + count - reused


def _changed_rects(before: np.ndarray, after: np.ndarray, tile: int) -> np.ndarray:
    """The cells where ``after`` differs from ``before`` (int8 grids of one shape) as
    rectangles (x, y, width, height): each the cells of an 8-connected group of ``tile`` ×
    ``tile`` tiles that hold a change, their bounding box cut to the grid. Every changed cell
    is in one; none is empty."""
    height, width = after.shape
    cells = changed_cells(before.reshape(-1), after.reshape(-1))
    marked = np.zeros((-(-height // tile), -(-width // tile)), dtype=np.bool_)
    marked[cells // width // tile, cells % width // tile] = True
    return _tile_groups(marked, tile, height, width)


@njit(cache=True)
def _tile_groups(marked, tile, height, width):
    """The bounding boxes in cells (x, y, width, height) of the 8-connected groups of marked
    tiles, cut to the grid (``marked`` is cleared)."""
    rows, cols = marked.shape
    rects = np.empty((rows * cols, 4), dtype=np.int64)
    stack = np.empty(rows * cols, dtype=np.int64)
    count = 0
    for start in np.flatnonzero(marked.ravel()):
        if not marked[start // cols, start % cols]:
            continue
        marked[start // cols, start % cols] = False
        stack[0], depth = start, 1
        r0, r1, c0, c1 = rows, -1, cols, -1
        while depth:
            depth -= 1
            r, c = stack[depth] // cols, stack[depth] % cols
            r0, r1, c0, c1 = min(r0, r), max(r1, r), min(c0, c), max(c1, c)
            for rr in range(max(r - 1, 0), min(r + 2, rows)):
                for cc in range(max(c - 1, 0), min(c + 2, cols)):
                    if marked[rr, cc]:
                        marked[rr, cc] = False
                        stack[depth] = rr * cols + cc
                        depth += 1
        x, y = c0 * tile, r0 * tile
        rects[count] = x, y, min((c1 + 1) * tile, width) - x, min((r1 + 1) * tile, height) - y
        count += 1
    return rects[:count]


@contextmanager
def _reading(path: Path, what: str, error: type[Exception]) -> Iterator[None]:
    """mcap and the decoders raise many kinds on damaged input: one ``error`` line for all."""
    try:
        yield
    except error:
        raise
    except Exception as exc:
        raise error(f"{path}: damaged {what} ({type(exc).__name__}: {str(exc)[:80]}); replay "
                    "the log again") from None


def _last_at(path: Path, topic: str, at_ns: int | None, error: type[Exception]
             ) -> tuple[int, bytes] | None:
    """The last message on ``topic`` at or before ``at_ns`` (else the first), read backwards
    through the index: only the chunks that hold it are decompressed."""
    from mcap.reader import make_reader

    with open(regular_file(path, error), "rb") as f:
        reader = make_reader(f)
        end = None if at_ns is None else at_ns + 1  # end_time is exclusive
        for _, _, message in reader.iter_messages(topics=[topic], end_time=end, reverse=True):
            return message.log_time, bytes(message.data)
        for _, _, message in reader.iter_messages(topics=[topic]):
            return message.log_time, bytes(message.data)
    return None


def snapshot_at(path: str | Path, at_ns: int | None = None, error: type[Exception] = LogError
                ) -> tuple[int, np.ndarray] | None:
    """The boxes of the snapshot at ``at_ns`` (the last at or before it, else the first;
    default the last of all) and its stamp; None when the file holds none."""
    found = _snapshots(Path(path), [2**63 - 1 if at_ns is None else at_ns], error)
    return next(iter(found.values()), None)


def read_occupancy(path: str | Path, at_ns: int | None = None,
                   error: type[Exception] = LogError
                   ) -> tuple[int, GridGeometry, np.ndarray] | None:
    """The occupancy grid at ``at_ns`` (as the last evaluation at or before it left it, else
    the first; default the last of all): the last whole grid and the updates after it. Its
    stamp (of the last message applied), geometry and (height, width) int8 cells; None when
    the file holds none (replayed without one)."""
    from mcap.reader import make_reader

    path = Path(path)
    with _reading(path, "occupancy grid", error):
        found = _last_at(path, GRID_TOPIC, at_ns, error)
        if found is None:
            return None
        stamp, data = found
        resolution, (x0, y0), whole = cdr.decode_occupancy_grid(data)
        grid = whole.copy()
        with open(regular_file(path, error), "rb") as f:  # the updates after it, in file order
            for _, channel, message in make_reader(f).iter_messages(
                    topics=[GRID_TOPIC, GRID_UPDATES_TOPIC], start_time=stamp,
                    end_time=None if at_ns is None else max(at_ns, stamp) + 1,
                    log_time_order=False):
                if channel.topic == GRID_TOPIC:
                    if message.log_time == stamp and bytes(message.data) == data:
                        grid[:] = whole  # that grid: the updates from here on
                    continue
                x, y, cells = cdr.decode_occupancy_grid_update(message.data)
                if x < 0 or y < 0 or x + cells.shape[1] > grid.shape[1] or \
                        y + cells.shape[0] > grid.shape[0]:
                    raise ValueError(f"an update at {message.log_time} outside the grid")
                grid[y:y + cells.shape[0], x:x + cells.shape[1]] = cells
                stamp = message.log_time
        resolution = float(f"{resolution:.7g}")  # the message's float32, as it was given
        return stamp, GridGeometry(x0, y0, resolution, grid.shape[1], grid.shape[0]), grid


def read_snapshots(path: str | Path, stamps: Iterable[int] | None = None,
                   error: type[Exception] = LogError) -> dict[int, np.ndarray]:
    """The snapshots' (N, 4) boxes by stamp, in the order of their ids: every one, or for each
    of ``stamps`` the last one at or before it (else the first). A damaged file raises
    ``error`` with one line naming it."""
    found = _snapshots(Path(path), None if stamps is None else sorted(set(stamps)), error)
    return {stamp: boxes for stamp, (_, boxes) in found.items()}


def _is_keyframe(data: bytes) -> bool:
    """Whether a /map/fars message starts with a DELETEALL marker."""
    return cdr.first_marker_action(data) == cdr.DELETEALL


def _snapshots(path: Path, wanted: list[int] | None, error: type[Exception]
               ) -> dict[int, tuple[int, np.ndarray]]:
    """Play the deltas from the start: {wanted stamp (or every stamp): (the stamp of its
    snapshot, its boxes)}."""
    from mcap.reader import make_reader

    boxes: dict[int, tuple[float, float, float, float]] = {}
    chosen: dict[int, tuple[int, np.ndarray]] = {}
    pending = list(wanted or [])[::-1]  # ascending, popped from the end

    def current() -> np.ndarray:
        return np.array([boxes[i] for i in sorted(boxes)], dtype=np.float64).reshape(-1, 4)

    def settle(before: float, stamp: int) -> None:
        """Every wanted stamp before ``before`` gets the map as it is now, made at ``stamp``."""
        if pending and pending[-1] < before:
            snapshot = (stamp, current())
            while pending and pending[-1] < before:
                chosen[pending.pop()] = snapshot

    last, whole = None, False
    with _reading(path, "map snapshots", error), open(regular_file(path, error), "rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=[MAP_TOPIC]):
            t = message.log_time
            if last is not None:
                settle(t, last)
            # A file whose first message is not a keyframe is of the version before changes:
            # one TRIANGLE_LIST marker holding the whole map in every message.
            whole = whole or (last is None and not _is_keyframe(message.data))
            if whole:
                rows = cdr.triangle_boxes(cdr.decode_triangle_points(message.data))
                replace, deleted = True, np.empty(0, dtype=np.int64)
                ids, added = np.arange(len(rows)), rows
            else:
                replace, deleted, ids, added = cdr.decode_box_markers(message.data)
            if replace:
                boxes.clear()
            for i in deleted.tolist():
                boxes.pop(i, None)
            boxes.update(zip(ids.tolist(), map(tuple, added.tolist()), strict=True))
            if wanted is None:
                chosen[t] = (t, current())
            elif last is None:  # stamps before the first snapshot get the first
                settle(t, t)
            last = t
        if last is not None:
            settle(float("inf"), last)
    return chosen
