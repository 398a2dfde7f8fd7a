"""map.mcap has one owner: what MapWriter writes, read_snapshots gives back exactly, and
Foxglove's decoder (rosbags) sees the same boxes."""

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
    KEYFRAME_AFTER,
    MAP_TOPIC,
    BoxIds,
    MapWriter,
    read_snapshots,
    snapshot_at,
)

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
