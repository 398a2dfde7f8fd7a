"""map.mcap has one owner: what MapWriter writes, read_snapshots and read_occupancy give back
exactly, and a viewer's decoding (rosbags) sees the same boxes and grids."""

from __future__ import annotations

import heapq
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from pafart_tools import LogError
from pafart_tools.logio import codecs
from pafart_tools.mapfile import (
    GRID_TOPIC,
    GRID_UPDATES_TOPIC,
    KEYFRAME_AFTER,
    MAP_TOPIC,
    BoxIds,
    MapWriter,
    _changed_rects,
    read_occupancy,
    read_snapshots,
    snapshot_at,
)
from pafart_tools.occupancy import GridGeometry

finite = st.floats(-1e4, 1e4, allow_nan=False)


def _boxes(raw: np.ndarray) -> np.ndarray:
    lo, hi = np.minimum(raw[:, :2], raw[:, 2:]), np.maximum(raw[:, :2], raw[:, 2:])
    return np.concatenate([lo, hi], axis=1)


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 30), st.just(4)), elements=finite))
def test_vertex_encodings_read_back_exactly(raw: np.ndarray) -> None:
    boxes = _boxes(raw)
    assert np.array_equal(codecs.triangle_boxes(codecs.box_triangles(boxes, 0.01)), boxes)
    assert np.array_equal(codecs.outline_boxes(codecs.box_outlines(boxes)), boxes)


def _rows(boxes: np.ndarray) -> list[tuple]:
    return sorted(map(tuple, boxes.tolist()))


def test_snapshots_round_trip_and_pick_the_last_before(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    written = {t: _boxes(rng.uniform(-5, 5, (n, 4))) for t, n in ((10, 3), (20, 0), (30, 7))}
    writer = MapWriter(tmp_path / "map.mcap")
    for t, boxes in written.items():
        writer.snapshot(t, boxes)
    writer.close()
    every = read_snapshots(tmp_path / "map.mcap")
    assert list(every) == [10, 20, 30]
    for t, boxes in written.items():
        assert _rows(every[t]) == _rows(boxes)
    picked = read_snapshots(tmp_path / "map.mcap", [5, 10, 29, 10**12])
    assert _rows(picked[5]) == _rows(written[10])  # before the first: the first
    assert picked[29].shape == (0, 4)
    assert _rows(picked[10**12]) == _rows(written[30])
    assert snapshot_at(tmp_path / "map.mcap", 25)[0] == 20
    assert snapshot_at(tmp_path / "map.mcap")[0] == 30


def _foxglove(path: Path) -> dict[int, dict[int, tuple]]:
    """What a viewer draws after each message: the MarkerArrays decoded by rosbags and applied
    as ROS says (DELETEALL clears, DELETE removes an id, ADD sets one), not by our reader."""
    from mcap.reader import make_reader

    drawn: dict[int, tuple] = {}
    states = {}
    with open(path, "rb") as f:
        for schema, _, message in make_reader(f).iter_messages(topics=[MAP_TOPIC]):
            for m in codecs.typestore().deserialize_cdr(message.data, schema.name).markers:
                assert m.header.frame_id == "map" and m.ns == "fars"
                if m.action == 3:
                    drawn.clear()
                elif m.action == 2:
                    del drawn[m.id]  # only ids that are drawn are deleted
                else:
                    assert m.action == 0 and m.type == codecs.TRIANGLE_LIST
                    points = np.array([(p.x, p.y, p.z) for p in m.points])
                    assert np.array_equal(codecs.box_triangles(codecs.triangle_boxes(points),
                                                               0.01), points)
                    drawn[m.id] = tuple(codecs.triangle_boxes(points)[0])
            states[message.log_time] = dict(drawn)
    return states


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), steps=st.integers(1, 40), pool=st.integers(1, 12))
def test_deltas_and_keyframes_replay_every_snapshot(tmp_path_factory, seed: int, steps: int,
                                                    pool: int) -> None:
    """Maps that keep, lose, regain and duplicate boxes: every snapshot reads back (ours and a
    viewer's reading alike), and once enough has changed a keyframe is written."""
    rng = np.random.default_rng(seed)
    candidates = _boxes(rng.uniform(-5, 5, (pool, 4)))
    path = tmp_path_factory.mktemp("deltas") / "map.mcap"
    writer = MapWriter(path)
    written = {}
    for t in range(1, steps + 1):
        written[t] = candidates[rng.integers(0, pool, rng.integers(0, 2 * pool))]
        writer.snapshot(t, written[t])
    writer.close()
    every = read_snapshots(path)
    drawn = _foxglove(path)
    for t, boxes in written.items():
        assert _rows(every[t]) == _rows(boxes)
        assert sorted(drawn[t].values()) == _rows(boxes)
        assert np.array_equal(every[t], np.array([drawn[t][i] for i in sorted(drawn[t])]
                                                 ).reshape(-1, 4))


class _DictIds:
    """The id rules as first written, box by box with a dict: the reference for BoxIds."""

    def __init__(self) -> None:
        self.ids: dict[bytes, list[int]] = {}
        self.free: list[int] = []
        self.next_id = 0

    def diff(self, rects: np.ndarray) -> tuple[list[int], list[int], list[int]]:
        last, now, ids, added = self.ids, {}, [], []
        for row, key in enumerate(np.ascontiguousarray(rects, "<f8").reshape(-1, 4)
                                  .view("V32").ravel().tolist()):
            kept = last.get(key)
            if kept:
                ids.append(kept.pop())
            else:
                if self.free:
                    ids.append(heapq.heappop(self.free))
                else:
                    ids.append(self.next_id)
                    self.next_id += 1
                added.append(row)
            now.setdefault(key, []).append(ids[-1])
        deleted = [i for gone in last.values() for i in gone]
        for i in deleted:
            heapq.heappush(self.free, i)
        self.ids = now
        return ids, added, deleted


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), steps=st.integers(1, 30), pool=st.integers(1, 8))
def test_box_ids_follow_the_rules_box_for_box(seed: int, steps: int, pool: int) -> None:
    """Ids, new rows and deleted ids (in order) equal the dict reference's after every snapshot
    of maps that keep, lose, regain and duplicate boxes, -0.0 and 0.0 apart (bits decide)."""
    rng = np.random.default_rng(seed)
    candidates = _boxes(rng.choice([-1.0, -0.0, 0.0, 0.5, 2.0], (pool, 4)))
    ours, reference = BoxIds(), _DictIds()
    for _ in range(steps):
        rects = candidates[rng.integers(0, pool, rng.integers(0, 3 * pool))]
        ids, added, deleted = ours.diff(rects)
        assert (ids.tolist(), added.tolist(), deleted.tolist()) == reference.diff(rects)


def test_a_box_keeps_its_id_and_deltas_stay_small(tmp_path: Path) -> None:
    """A growing map of unchanged boxes writes each box once, plus the keyframes."""
    rng = np.random.default_rng(1)
    boxes = _boxes(rng.uniform(-5, 5, (400, 4)))
    path = tmp_path / "map.mcap"
    writer = MapWriter(path)
    for t in range(1, 401):
        writer.snapshot(t, boxes[:t])
    writer.close()
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        markers = [codecs.decode_box_markers(m.data) for _, _, m in
                   make_reader(f).iter_messages(topics=[MAP_TOPIC])]
    keyframes = [k for k, (replace, *_) in enumerate(markers) if replace]
    written = sum(len(ids) + len(deleted) for _, deleted, ids, _ in markers)
    assert keyframes[0] == 0 and len(keyframes) < 10  # sizes 1, 5, 25, 125: geometric
    assert written < 400 * (1 + 2 / KEYFRAME_AFTER)
    assert all(len(deleted) == 0 for _, deleted, _, _ in markers)
    last = read_snapshots(path, [400])[400]
    assert np.array_equal(last, boxes)  # ids in the order the boxes came


def test_foxglove_sees_the_same_boxes(tmp_path: Path) -> None:
    boxes = np.array([[0.0, 0.0, 1.0, 2.0], [3.0, -1.0, 3.5, 0.5]])
    writer = MapWriter(tmp_path / "map.mcap")
    writer.snapshot(7, boxes)
    writer.snapshot(8, boxes[1:])
    writer.close()
    drawn = _foxglove(tmp_path / "map.mcap")
    assert drawn == {7: {0: tuple(boxes[0]), 1: tuple(boxes[1])}, 8: {1: tuple(boxes[1])}}


def test_a_damaged_map_is_one_error(tmp_path: Path) -> None:
    path = tmp_path / "map.mcap"
    writer = MapWriter(path)
    writer.snapshot(1, np.array([[0.0, 0.0, 1.0, 1.0]]))
    writer.close()
    data = bytearray(path.read_bytes())
    data[len(data) // 2:] = b"\x00" * (len(data) - len(data) // 2)
    path.write_bytes(bytes(data))
    with pytest.raises(LogError, match=r"map\.mcap: damaged map snapshots"):
        read_snapshots(path)


_name = st.text(st.characters(min_codepoint=33, max_codepoint=126), max_size=12)


@settings(max_examples=100, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(0, 12), st.just(4)), elements=finite),
       st.lists(st.integers(0, 2**31 - 1), max_size=12), st.booleans(), _name, _name,
       st.integers(0, 2**40))
def test_box_markers_are_valid_cdr_and_read_back_exactly(raw, deleted, replace, frame, ns,
                                                         stamp) -> None:
    """Every alignment the names and counts can give: rosbags reads the message and writes it
    back byte for byte, and our decoder gets the exact boxes, ids and deletions."""
    boxes = _boxes(raw)
    ids = np.arange(len(boxes)) * 7 + 3
    data = codecs.encode_box_markers(stamp, frame, ns, ids, boxes, (0.1, 0.2, 0.3, 0.4), 0.01,
                                     np.array(deleted), replace)
    ts = codecs.typestore()
    message = ts.deserialize_cdr(data, "visualization_msgs/msg/MarkerArray")
    assert ts.serialize_cdr(message, "visualization_msgs/msg/MarkerArray") == data
    assert [m.action for m in message.markers] == [3] * replace + [2] * len(deleted) + \
        [0] * len(boxes)
    got_replace, got_deleted, got_ids, got_boxes = codecs.decode_box_markers(data)
    assert got_replace == replace and got_deleted.tolist() == deleted
    assert got_ids.tolist() == ids.tolist() and np.array_equal(got_boxes, boxes)


def test_a_map_of_the_version_before_changes_still_reads(tmp_path: Path) -> None:
    """Bundles written before the changes hold one TRIANGLE_LIST marker with the whole map per
    message: read as they were, box for box in their order."""
    from pafart_tools.logio import LogWriter

    rng = np.random.default_rng(2)
    written = {t: _boxes(rng.uniform(-5, 5, (n, 4))) for t, n in ((1, 4), (2, 1), (3, 6))}
    with LogWriter(tmp_path / "map.mcap", {"source": "replay"}, compression="zstd") as writer:
        for t, boxes in written.items():
            writer.write_raw(MAP_TOPIC, "visualization_msgs/msg/MarkerArray", t,
                             codecs.encode_triangle_marker(t, "map", "fars", 0,
                                                           codecs.box_triangles(boxes, 0.01),
                                                           (0.85, 0.2, 0.2, 0.6)))
    every = read_snapshots(tmp_path / "map.mcap")
    assert list(every) == [1, 2, 3]
    for t, boxes in written.items():
        assert np.array_equal(every[t], boxes)


# ---- the occupancy grid: whole, then updates ------------------------------------------------


def _tile_groups(before: np.ndarray, after: np.ndarray, tile: int) -> set[tuple]:
    """The reference for _changed_rects: the tiles holding a change, grouped by flood fill
    over a set, each group's bounding box in cells cut to the grid."""
    height, width = after.shape
    tiles = {(int(i) // tile, int(j) // tile) for i, j in np.argwhere(before != after)}
    rects = set()
    while tiles:
        group, todo = [], [tiles.pop()]
        while todo:
            r, c = todo.pop()
            group.append((r, c))
            for near in [(r + dr, c + dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)]:
                if near in tiles:
                    tiles.remove(near)
                    todo.append(near)
        rows, cols = [r for r, _ in group], [c for _, c in group]
        x, y = min(cols) * tile, min(rows) * tile
        rects.add((x, y, min((max(cols) + 1) * tile, width) - x,
                   min((max(rows) + 1) * tile, height) - y))
    return rects


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), height=st.integers(1, 40), width=st.integers(1, 40),
       tile=st.integers(1, 9), density=st.sampled_from([0.0, 0.002, 0.02, 0.2, 1.0]))
def test_changed_rects_are_the_groups_of_tiles_that_changed(seed, height, width, tile,
                                                            density) -> None:
    rng = np.random.default_rng(seed)
    before = rng.choice(np.array([-1, 0, 100], dtype=np.int8), (height, width))
    after = before.copy()
    flip = rng.random((height, width)) < density
    after[flip] = np.where(before[flip] == 100, 0, 100)
    rects = _changed_rects(before, after, tile)
    assert set(map(tuple, rects.tolist())) == _tile_groups(before, after, tile)
    assert len(rects) == len(set(map(tuple, rects.tolist())))
    covered = np.zeros(after.shape, dtype=np.bool_)
    for x, y, w, h in rects.tolist():
        assert w > 0 and h > 0
        covered[y:y + h, x:x + w] = True
    assert covered[before != after].all()


def _viewer_grids(path: Path) -> dict[int, np.ndarray]:
    """What RViz's Map display holds after each message: a /map grid decoded by rosbags
    replaces it, a /map_updates message copies its rows in, as map_msgs says; not our reader."""
    from mcap.reader import make_reader

    held, grid = {}, None
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(
                topics=[GRID_TOPIC, GRID_UPDATES_TOPIC]):
            m = codecs.typestore().deserialize_cdr(message.data, schema.name)
            assert m.header.frame_id == "map"
            if channel.topic == GRID_TOPIC:
                assert schema.name == "nav_msgs/msg/OccupancyGrid"
                grid = np.array(m.data, dtype=np.int8).reshape(m.info.height, m.info.width)
            else:
                assert schema.name == "map_msgs/msg/OccupancyGridUpdate"
                assert m.x >= 0 and m.x + m.width <= grid.shape[1]
                assert m.y >= 0 and m.y + m.height <= grid.shape[0]
                grid[m.y:m.y + m.height, m.x:m.x + m.width] = np.asarray(
                    m.data, dtype=np.int8).reshape(m.height, m.width)
            held[message.log_time] = grid.copy()
    return held


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), steps=st.integers(1, 30))
def test_grids_read_back_at_every_evaluation(tmp_path_factory, seed: int, steps: int) -> None:
    """Grids that stay, change in a few cells, change whole or change size: read back at every
    evaluation by our reader and by a viewer's, each update inside its grid, and the cells
    updated since the last whole grid never more than KEYFRAME_AFTER times its cells."""
    rng = np.random.default_rng(seed)
    path = tmp_path_factory.mktemp("grids") / "map.mcap"
    writer = MapWriter(path)
    g = GridGeometry(-1.5, 2.0, 0.05, int(rng.integers(1, 30)), int(rng.integers(1, 30)))
    grid = np.full(g.shape, -1, dtype=np.int8)
    written = {}
    for t in range(1, steps + 1):
        kind = rng.integers(0, 8)
        if kind == 7:
            g = GridGeometry(g.x0, g.y0, g.resolution, int(rng.integers(1, 30)),
                             int(rng.integers(1, 30)))
            grid = np.full(g.shape, -1, dtype=np.int8)
        cells = rng.random(g.shape) < (0.9 if kind == 6 else 0.0 if kind < 2 else 0.02)
        grid[cells] = rng.choice(np.array([-1, 0, 100], dtype=np.int8), int(cells.sum()))
        written[t] = (g, grid.copy())
        writer.snapshot(t * 10, np.empty((0, 4)), written[t])
    writer.close()
    held = _viewer_grids(path)
    for t, (g, grid) in written.items():
        stamp, got_g, got = read_occupancy(path, t * 10)
        assert np.array_equal(got, grid) and stamp <= t * 10
        assert (got_g.x0, got_g.y0, got_g.resolution, got_g.shape) == \
            (g.x0, g.y0, g.resolution, g.shape)
        assert np.array_equal(held[max(s for s in held if s <= t * 10)], grid)
        assert np.array_equal(read_occupancy(path, t * 10 + 5)[2], grid)  # between two
    assert np.array_equal(read_occupancy(path, 0)[2], written[1][1])  # before the first
    assert np.array_equal(read_occupancy(path)[2], written[steps][1])
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        updated, size = 0, 0
        for _, channel, message in make_reader(f).iter_messages(
                topics=[GRID_TOPIC, GRID_UPDATES_TOPIC]):
            if channel.topic == GRID_TOPIC:
                updated, size = 0, codecs.decode_occupancy_grid(message.data)[2].size
            else:
                updated += codecs.decode_occupancy_grid_update(message.data)[2].size
                assert updated <= KEYFRAME_AFTER * size


def test_a_grid_that_changes_a_little_is_written_whole_once(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    g = GridGeometry(0.0, 0.0, 0.05, 200, 150)
    grid = np.full(g.shape, -1, dtype=np.int8)
    writer = MapWriter(tmp_path / "map.mcap")
    for t in range(50):
        grid[(7 * t) % 150, (13 * t) % 200] = 0
        writer.snapshot(t, np.empty((0, 4)), (g, grid))
    writer.close()
    with open(tmp_path / "map.mcap", "rb") as f:
        sizes = {}
        for _, channel, message in make_reader(f).iter_messages(
                topics=[GRID_TOPIC, GRID_UPDATES_TOPIC]):
            sizes.setdefault(channel.topic, []).append(len(message.data))
    assert len(sizes[GRID_TOPIC]) == 1 and len(sizes[GRID_UPDATES_TOPIC]) == 49
    assert max(sizes[GRID_UPDATES_TOPIC]) < 200  # one tile of 8 × 8 cells, and the header
    assert np.array_equal(read_occupancy(tmp_path / "map.mcap")[2], grid)


def test_a_grid_of_the_version_before_updates_still_reads(tmp_path: Path) -> None:
    """Bundles written before /map_updates hold the whole grid at every evaluation."""
    from pafart_tools.logio import LogWriter

    rng = np.random.default_rng(3)
    grids = {t: rng.choice(np.array([-1, 0, 100], dtype=np.int8), (4, 6)) for t in (5, 6, 7)}
    with LogWriter(tmp_path / "map.mcap", {"source": "replay"}, compression="zstd") as writer:
        for t, grid in grids.items():
            writer.write_raw(GRID_TOPIC, "nav_msgs/msg/OccupancyGrid", t,
                             codecs.encode_occupancy_grid(t, "map", 0.1, (1.0, 2.0), grid))
    for t, grid in grids.items():
        assert read_occupancy(tmp_path / "map.mcap", t)[0] == t
        assert np.array_equal(read_occupancy(tmp_path / "map.mcap", t)[2], grid)


def test_an_update_outside_its_grid_is_one_error(tmp_path: Path) -> None:
    from pafart_tools.logio import LogWriter

    grid = np.zeros((4, 6), dtype=np.int8)
    with LogWriter(tmp_path / "map.mcap", {"source": "replay"}, compression="zstd") as writer:
        writer.write_raw(GRID_TOPIC, "nav_msgs/msg/OccupancyGrid", 1,
                         codecs.encode_occupancy_grid(1, "map", 0.1, (0.0, 0.0), grid))
        writer.write_raw(GRID_UPDATES_TOPIC, "map_msgs/msg/OccupancyGridUpdate", 2,
                         codecs.encode_occupancy_grid_update(2, "map", 5, 0, grid[:2, :2]))
    assert np.array_equal(read_occupancy(tmp_path / "map.mcap", 1)[2], grid)
    with pytest.raises(LogError, match=r"map\.mcap: damaged occupancy grid .*outside the grid"):
        read_occupancy(tmp_path / "map.mcap", 2)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 6), st.integers(0, 6), st.integers(-2**31, 2**31 - 1),
       st.integers(-2**31, 2**31 - 1), _name, st.integers(0, 2**40), st.integers(0, 2**32 - 1))
def test_grid_updates_are_valid_cdr(height, width, x, y, frame, stamp, seed) -> None:
    """Every alignment the frame name and the cell count can give: rosbags reads the update
    and writes it back byte for byte, and our decoder gets the cells."""
    cells = np.random.default_rng(seed).integers(-1, 101, (height, width)).astype(np.int8)
    data = codecs.encode_occupancy_grid_update(stamp, frame, x, y, cells)
    ts = codecs.typestore()
    message = ts.deserialize_cdr(data, "map_msgs/msg/OccupancyGridUpdate")
    assert ts.serialize_cdr(message, "map_msgs/msg/OccupancyGridUpdate") == data
    assert (message.header.frame_id, message.x, message.y) == (frame, x, y)
    assert (message.header.stamp.sec, message.header.stamp.nanosec) == divmod(stamp, 10**9)
    got_x, got_y, got = codecs.decode_occupancy_grid_update(data)
    assert (got_x, got_y) == (x, y) and np.array_equal(got, cells)
