"""map.mcap has one owner: what MapWriter writes, read_snapshots gives back exactly, and
Foxglove's decoder (rosbags) sees the same boxes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from pafart_tools import LogError
from pafart_tools.logio import codecs
from pafart_tools.mapfile import MAP_TOPIC, MapWriter, read_snapshots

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
        assert np.array_equal(every[t], boxes)
    picked = read_snapshots(tmp_path / "map.mcap", [5, 10, 29, 10**12])
    assert np.array_equal(picked[5], written[10])  # before the first: the first
    assert np.array_equal(picked[29], written[20]) and picked[29].shape == (0, 4)
    assert np.array_equal(picked[10**12], written[30])


def test_foxglove_sees_the_same_boxes(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    boxes = np.array([[0.0, 0.0, 1.0, 2.0], [3.0, -1.0, 3.5, 0.5]])
    writer = MapWriter(tmp_path / "map.mcap")
    writer.snapshot(7, boxes)
    writer.close()
    with open(tmp_path / "map.mcap", "rb") as f:
        [(schema, _, message)] = list(make_reader(f).iter_messages(topics=[MAP_TOPIC]))
    decoded = codecs.typestore().deserialize_cdr(message.data, schema.name)
    marker = decoded.markers[0]
    assert marker.type == codecs.TRIANGLE_LIST and marker.header.frame_id == "map"
    points = np.array([(p.x, p.y, p.z) for p in marker.points])
    assert np.array_equal(codecs.triangle_boxes(points), boxes)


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
