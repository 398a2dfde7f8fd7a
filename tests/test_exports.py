"""The map in a robot stack's formats (OccupancyGrid, map_server's YAML + PGM, boxes as CSV and
GeoJSON) and trajectories for evo (TUM, KITTI), checked against references of their own."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import one_error_line
from hypothesis import given, settings
from hypothesis import strategies as st

from cli.main import cli
from pafart_tools.logio import open_log
from pafart_tools.mapfile import read_occupancy, read_snapshots
from pafart_tools.occupancy import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    FreeSpace,
    _trace_beams,
    box_cells,
    changed_cells,
    grid_geometry,
    occupancy,
)
from pafart_tools.replay import replay


def _covered(rects: np.ndarray, g) -> np.ndarray:
    """Cell by cell: the half-open cell [x, x + r) meets the closed box [x0, x1]."""
    mask = np.zeros(g.shape, dtype=bool)
    for j in range(g.height):
        cy = g.y0 + j * g.resolution
        for i in range(g.width):
            cx = g.x0 + i * g.resolution
            mask[j, i] = any(x0 < cx + g.resolution and x1 >= cx and
                             y0 < cy + g.resolution and y1 >= cy for x0, y0, x1, y1 in rects)
    return mask


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 12))
def test_box_cells_equal_a_cell_by_cell_rasteriser(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    g = grid_geometry((-0.37, 0.21, 1.0 + rng.uniform(0, 1), 0.9 + rng.uniform(0, 1)),
                      rng.uniform(0.03, 0.3))
    lo = rng.uniform(-0.8, 2.2, size=(n, 2))  # some boxes outside the grid, some thin
    size = rng.uniform(0, 0.6, size=(n, 2)) * (rng.uniform(size=(n, 1)) > 0.2)
    rects = np.hstack([lo, lo + size])
    assert (box_cells(rects, g) == _covered(rects, g)).all()


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 12), st.sampled_from([bool, np.int64]))
def test_occupancy_is_occupied_boxes_over_free_cells_over_unknown(seed: int, n: int,
                                                                  kind) -> None:
    """Cell by cell: OCCUPIED in a box, else FREE where the mask says free, else UNKNOWN (the
    mask may come as any truthy array)."""
    rng = np.random.default_rng(seed)
    g = grid_geometry((-0.37, 0.21, 1.5, 1.4), rng.uniform(0.03, 0.3))
    lo = rng.uniform(-0.8, 2.2, size=(n, 2))
    rects = np.hstack([lo, lo + rng.uniform(0, 0.6, size=(n, 2))])
    free = (rng.random(g.shape) < 0.5).astype(kind) * (3 if kind is np.int64 else 1)
    expected = np.where(_covered(rects, g), OCCUPIED, np.where(free != 0, FREE, UNKNOWN))
    got = occupancy(rects, g, free)
    assert got.dtype == np.int8 and np.array_equal(got, expected)


def _crossed(sx, sy, ex, ey, g) -> set[tuple[int, int]]:
    """Cells whose interior the segment passes through (Liang–Barsky clipping), but the end's."""
    out = set()
    end = (math.floor((ex - g.x0) / g.resolution), math.floor((ey - g.y0) / g.resolution))
    for j in range(g.height):
        for i in range(g.width):
            a, b = g.x0 + i * g.resolution, g.y0 + j * g.resolution
            t0, t1 = 0.0, 1.0
            for p, q in ((-(ex - sx), sx - a), (ex - sx, a + g.resolution - sx),
                         (-(ey - sy), sy - b), (ey - sy, b + g.resolution - sy)):
                if p == 0:
                    if q < 0:
                        t0, t1 = 1.0, 0.0
                    continue
                t = q / p
                t0, t1 = (max(t0, t), t1) if p < 0 else (t0, min(t1, t))
            if t1 - t0 > 1e-9 and (i, j) != end:
                out.add((i, j))
    return out


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_beams_mark_exactly_the_cells_they_cross(seed: int) -> None:
    rng = np.random.default_rng(seed)
    g = grid_geometry((0.0, 0.0, 1.3, 0.9), rng.uniform(0.05, 0.2))
    sx, sy = rng.uniform(-0.2, 1.5), rng.uniform(-0.2, 1.1)
    ends = rng.uniform(-0.3, 1.6, size=(3, 2))
    free = np.zeros(g.shape, dtype=np.bool_)
    _trace_beams(free, g.x0, g.y0, g.resolution, sx, sy, ends[:, 0], ends[:, 1])
    expected = set().union(*(_crossed(sx, sy, ex, ey, g) for ex, ey in ends))
    assert {(i, j) for j, i in zip(*np.nonzero(free), strict=True)} == expected


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 70), st.sampled_from([0.0, 0.05, 0.5]),
       st.sampled_from([np.int8, np.bool_]))
def test_changed_cells_are_where_the_arrays_differ(seed, n, density, kind) -> None:
    rng = np.random.default_rng(seed)
    a = rng.integers(0, 2, n).astype(kind)
    b = a.copy()
    flip = rng.random(n) < density
    b[flip] = ~a[flip] if kind is np.bool_ else 1 - a[flip]
    start = int(rng.integers(0, n + 1))
    stop = int(rng.integers(start, n + 1))
    expected = np.flatnonzero(a[start:stop] != b[start:stop]) + start
    assert changed_cells(a, b, start, stop).tolist() == expected.tolist()
    assert changed_cells(a, b).tolist() == np.flatnonzero(a != b).tolist()


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 12))
def test_the_grid_kept_between_calls_equals_the_grid_built_afresh(seed: int, calls: int):
    """FreeSpace.grid recomputes only where cells turned free or boxes came or went: after
    scans from anywhere (some of unbounded range) and maps that keep, lose, regain,
    duplicate and move boxes (inside, across and outside the grid, thin ones and one over all
    of it), the grid is occupancy()'s."""
    from pafart_tools.types import Pose2D, Scan

    rng = np.random.default_rng(seed)
    g = grid_geometry((-0.4, 0.2, 1.2 + rng.uniform(0, 2), 0.9 + rng.uniform(0, 2)),
                      rng.uniform(0.02, 0.2))
    lo = rng.uniform(-1.0, 3.0, size=(10, 2))
    pool = np.hstack([lo, lo + rng.uniform(0, 0.5, size=(10, 2)) *
                      (rng.uniform(size=(10, 1)) > 0.2)])
    pool[0] = (-5.0, -5.0, 9.0, 9.0)
    space = FreeSpace(g)
    for _ in range(calls):
        for _ in range(rng.integers(0, 3)):
            beams = int(rng.integers(1, 40))
            scan = Scan(0, rng.uniform(0.0, 3.0, beams), -math.pi, 2 * math.pi / beams, 0.05,
                        2.5 if rng.uniform() < 0.8 else math.inf, "laser")
            space.observe(scan, Pose2D(*rng.uniform(-0.5, 2.5, 2), rng.uniform(-4, 4)))
        rects = pool[rng.integers(0, 10, rng.integers(0, 14))]
        rects = rects[rects[:, 0] > -5] if rng.uniform() < 0.8 else rects
        grid = space.grid(rects)
        assert np.array_equal(grid, occupancy(rects, g, space.free))
        assert not grid.flags.writeable


@pytest.fixture(scope="module")
def bundle(tmp_path_factory: pytest.TempPathFactory, smoke_log: Path) -> Path:
    return replay(smoke_log, tmp_path_factory.mktemp("export") / "b").path


def test_every_snapshot_has_an_occupancy_grid_that_agrees_with_its_boxes(bundle: Path) -> None:
    from mcap.reader import make_reader

    from pafart_tools.logio import codecs

    info = json.loads((bundle / "info.json").read_text())
    assert info["occupancy_resolution"] == 0.05
    snapshots = read_snapshots(bundle / "map.mcap")
    with open(bundle / "map.mcap", "rb") as f:
        whole = [(ch.message_encoding, s.name, m) for s, ch, m in
                 make_reader(f).iter_messages(topics=["/map"])]
    assert whole[0][2].log_time == min(snapshots)
    g = grid_geometry(info["world_bounds"], 0.05)
    for encoding, schema, m in whole:
        assert (encoding, schema) == ("cdr", "nav_msgs/msg/OccupancyGrid")
        message = codecs.typestore().deserialize_cdr(m.data, "nav_msgs/msg/OccupancyGrid")
        assert message.header.frame_id == "map"
        assert (message.info.width, message.info.height) == (g.width, g.height)
        assert (message.info.origin.position.x, message.info.origin.position.y) == (0.0, 0.0)
    for stamp, boxes in snapshots.items():
        _, at, grid = read_occupancy(bundle / "map.mcap", stamp)
        assert (at.width, at.height, at.x0, at.y0) == (g.width, g.height, 0.0, 0.0)
        assert set(np.unique(grid)) <= {-1, 0, 100}
        assert ((grid == 100) == _covered(boxes, g)).all(), stamp
    assert (grid == 0).sum() > 0.3 * grid.size  # the robot saw most of its small world


def test_free_cells_grow_and_are_crossed_by_the_log_beams(bundle: Path, smoke_log: Path):
    from pafart_tools.occupancy import FreeSpace
    from pafart_tools.perception import sensor_pose

    _, g, grid = read_occupancy(bundle / "map.mcap")
    space = FreeSpace(g)
    with open_log(smoke_log) as log:
        mount = log.metadata["laser"].get("mount", (0, 0, 0))
        from pafart_tools.types import Pose2D
        for step in log.steps():
            if step.laser is not None:
                space.observe(step.laser, sensor_pose(step.odom, Pose2D(*mount)))
    assert ((grid == 0) == (space.free & (grid != 100))).all()
    first = read_occupancy(bundle / "map.mcap", 0)[2]
    assert (first == 0).sum() < (grid == 0).sum()


def _pgm(path: Path) -> np.ndarray:
    data = path.read_bytes()
    parts = data.split(b"\n", 3)
    assert parts[0] == b"P5" and parts[2] == b"255"
    width, height = map(int, parts[1].split())
    pixels = np.frombuffer(parts[3], dtype=np.uint8)
    assert pixels.size == width * height
    return pixels.reshape(height, width)


def test_map_server_pair(bundle: Path, tmp_path: Path) -> None:
    out = tmp_path / "maps" / "map.yaml"
    result = CliRunner().invoke(cli, ["export", "map", str(bundle), "-o", str(out)])
    assert result.exit_code == 0, result.output
    keys = dict(line.split(": ", 1) for line in out.read_text().splitlines())
    assert set(keys) == {"image", "mode", "resolution", "origin", "negate", "occupied_thresh",
                         "free_thresh"}  # what nav2's map_server reads
    assert keys["image"] == "map.pgm" and float(keys["resolution"]) == 0.05
    assert json.loads(keys["origin"]) == [0.0, 0.0, 0.0] and keys["negate"] == "0"
    _, g, grid = read_occupancy(bundle / "map.mcap")
    pixels = np.flipud(_pgm(tmp_path / "maps" / "map.pgm"))  # image rows run top down
    occ = (255 - pixels.astype(float)) / 255  # map_server's reading, negate 0
    occupied = occ > float(keys["occupied_thresh"])
    free = occ < float(keys["free_thresh"])
    assert (occupied == (grid == 100)).all() and (free == (grid == 0)).all()
    boxes = read_snapshots(bundle / "map.mcap")
    assert (occupied == _covered(boxes[max(boxes)], g)).all()


def test_boxes_at_a_time_as_csv_and_geojson(bundle: Path, tmp_path: Path) -> None:
    snapshots = read_snapshots(bundle / "map.mcap")
    stamps = sorted(snapshots)
    at = (stamps[3] + stamps[4]) / 2e9  # between two snapshots: the earlier one
    for name in ("boxes.csv", "boxes.geojson"):
        result = CliRunner().invoke(cli, ["export", "map", str(bundle), "-o",
                                          str(tmp_path / name), "--at", str(at)])
        assert result.exit_code == 0, result.output
        assert f"t = {stamps[3] / 1e9:.3f} s" in result.stdout
    later = CliRunner().invoke(cli, ["export", "map", str(bundle), "-o", str(tmp_path / "l.csv"),
                                     "--at", "1.7e9"])  # Unix time, as a ROS log is stamped
    assert later.exit_code == 0 and f"t = {stamps[-1] / 1e9:.3f} s" in later.stdout
    expected = snapshots[stamps[3]]
    with open(tmp_path / "boxes.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["id"]) for r in rows] == list(range(len(expected)))
    assert np.array_equal([[float(r[k]) for k in ("x0", "y0", "x1", "y1")] for r in rows],
                          expected)
    collection = json.loads((tmp_path / "boxes.geojson").read_text())
    assert collection["type"] == "FeatureCollection"
    for k, feature in enumerate(collection["features"]):
        ring = np.array(feature["geometry"]["coordinates"][0])
        assert feature["properties"]["id"] == k and (ring[0] == ring[-1]).all()
        assert np.array_equal([*ring.min(0), *ring.max(0)], expected[k])


def _tum(path: Path) -> np.ndarray:
    rows = [list(map(float, line.split())) for line in path.read_text().splitlines()]
    assert all(len(r) == 8 for r in rows)
    return np.array(rows)


@pytest.mark.parametrize("source", ["odom", "truth"])
def test_tum_and_kitti_trajectories_round_trip(smoke_log: Path, tmp_path: Path, source: str):
    for name in ("t.tum", "t.kitti"):
        result = CliRunner().invoke(cli, ["export", "trajectory", str(smoke_log), "-o",
                                          str(tmp_path / name), "--source", source])
        assert result.exit_code == 0, result.output
    with open_log(smoke_log) as log:
        poses = [(s.stamp_ns, s.odom if source == "odom" else s.truth) for s in log.steps()]
    tum = _tum(tmp_path / "t.tum")
    assert len(tum) == len(poses)
    for row, (stamp, pose) in zip(tum, poses, strict=True):
        assert row[0] == pytest.approx(stamp / 1e9, abs=1e-9)
        assert (row[1], row[2], row[3]) == (pose.x, pose.y, 0.0)
        yaw = 2 * math.atan2(row[6], row[7])
        assert math.remainder(yaw - pose.theta, 2 * math.pi) == pytest.approx(0, abs=1e-12)
    kitti = np.loadtxt(tmp_path / "t.kitti").reshape(-1, 3, 4)
    assert np.allclose(kitti[:, :2, 3], [(p.x, p.y) for _, p in poses], atol=0)
    file_interface = pytest.importorskip("evo.tools.file_interface")
    evo_tum = file_interface.read_tum_trajectory_file(str(tmp_path / "t.tum"))
    assert np.allclose(evo_tum.timestamps, tum[:, 0]) and np.allclose(
        evo_tum.positions_xyz, tum[:, 1:4])
    evo_kitti = file_interface.read_kitti_poses_file(str(tmp_path / "t.kitti"))
    assert np.allclose(evo_kitti.positions_xyz, tum[:, 1:4])
    assert np.allclose(evo_kitti.orientations_quat_wxyz, evo_tum.orientations_quat_wxyz,
                       atol=1e-12) or np.allclose(evo_kitti.orientations_quat_wxyz,
                                                  -evo_tum.orientations_quat_wxyz, atol=1e-12)


def test_bad_exports_are_one_line_and_write_nothing(bundle: Path, smoke_log: Path,
                                                    tmp_path: Path) -> None:
    no_grid = replay(smoke_log, tmp_path / "no-grid", occupancy_resolution=0).path
    cases = [
        (["map", str(bundle), "-o", str(tmp_path / "m.png")], "a map is written as"),
        (["map", str(bundle), "-o", str(tmp_path / "m.csv"), "--at", "nan"], "--at must be"),
        (["map", str(bundle), "-o", str(tmp_path / "m.csv"), "--at", "2e10"], "64-bit"),
        (["map", str(no_grid), "-o", str(tmp_path / "m.yaml")], "holds no OccupancyGrid"),
        (["trajectory", str(smoke_log), "-o", str(tmp_path / "t.txt")],
         "a trajectory is written as"),
        (["trajectory", str(tmp_path / "no-grid" / "info.json"), "-o",
          str(tmp_path / "t.tum")], "info.json"),
    ]
    for args, needle in cases:
        result = CliRunner().invoke(cli, ["export", *args])
        assert result.exit_code == 2, (args, result.output)
        assert needle in one_error_line(result), args
    assert sorted(p.name for p in tmp_path.iterdir()) == ["no-grid"]


def test_grid_resolution_is_range_checked(smoke_log: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(cli, ["replay", str(smoke_log), "-o", str(tmp_path / "b"),
                                      "--grid-resolution", "1e-5"])
    assert result.exit_code == 2 and "grid resolution must lie in" in one_error_line(result)
    assert not (tmp_path / "b").exists()


def test_the_default_grid_coarsens_for_large_worlds_and_gives_up_past_100_m_cells() -> None:
    from pafart_tools.errors import ConfigError
    from pafart_tools.occupancy import MAX_CELLS, default_geometry

    assert default_geometry((0, 0, 40, 38)).resolution == 0.05
    big = default_geometry((0, 0, 2000, 500))  # 0.05 m would be 400 M cells
    assert big.resolution == 0.4 and big.width * big.height <= MAX_CELLS
    with pytest.raises(ConfigError, match="at most 16,000,000"):  # 0.2 m: 25 M cells
        grid_geometry((0, 0, 2000, 500), 0.2)
    assert default_geometry((0, 0, 1e6, 1e6)) is None  # the widest world a log may have
