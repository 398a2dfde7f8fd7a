"""Metric kernels against their plain definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from pafart_tools.geometry import boxes_within, ray_box_distance
from pafart_tools.metrics import (
    GroundTruth,
    LabelsExhausted,
    _free_intrusion_kernel,
    beam_metrics,
    false_occupied_area,
    map_metrics,
    phantom_count,
    point_box_distances,
    points_near_boxes,
)
from pafart_tools.types import Pose2D, Scan, WorldUpdate


def test_points_near_boxes_equals_all_pairs() -> None:
    rng = np.random.default_rng(1)
    for _ in range(30):
        points = rng.uniform(-1, 8, (2000, 2))
        corner = rng.uniform(0, 7, (80, 2))
        boxes = np.column_stack([corner, corner + rng.uniform(0, 0.6, (80, 2))])
        expected = point_box_distances(points, boxes) <= 0.05
        brute = np.array([min(math.hypot(max(b[0] - p[0], 0, p[0] - b[2]),
                                         max(b[1] - p[1], 0, p[1] - b[3])) for b in boxes)
                          <= 0.05 for p in points[:200]])
        assert np.array_equal(points_near_boxes(points, boxes, 0.05), expected)
        assert np.array_equal(expected[:200], brute)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.5, 5000.0), st.floats(0.0, 3.0), st.integers(0, 2**32 - 1))
def test_points_near_boxes_equals_all_pairs_at_any_scale(extent: float, tol: float,
                                                          seed: int) -> None:
    """From a room to a campus (the grid's cells grow with the extent and with tol past a
    metre): the same answer as every pair, for points and boxes anywhere in the extent."""
    rng = np.random.default_rng(seed)
    points = rng.uniform(-extent / 3, extent, (300, 2))
    corner = rng.uniform(-extent / 3, extent, (40, 2))
    boxes = np.column_stack([corner, corner + rng.uniform(0, extent / 50, (40, 2))])
    assert np.array_equal(points_near_boxes(points, boxes, tol),
                          point_box_distances(points, boxes) <= tol)


def test_false_area_of_one_far_and_of_fars_outside_the_bounds() -> None:
    """One FAR alone is its grown box's area; FARs wholly outside the bounds make none."""
    none = np.zeros((0, 4))
    one = np.array([[1.0, 1.0, 1.5, 1.2]])
    assert math.isclose(false_occupied_area(one, none, (0, 0, 4, 3), 0.1), 0.7 * 0.4)
    outside = np.array([[5.0, 5.0, 6.0, 6.0], [-3.0, 1.0, -2.0, 2.0]])
    assert false_occupied_area(outside, none, (0, 0, 4, 3), 0.1) == 0.0


def test_points_near_boxes_at_the_edges_of_its_input() -> None:
    """One point, one box, no points, no boxes: the index's early exits are for empty input
    only."""
    box = np.array([[0.0, 0.0, 1.0, 1.0]])
    near = np.array([[0.5, 0.5]])
    assert points_near_boxes(near, box, 0.05).tolist() == [True]
    assert points_near_boxes(np.array([[0.5, 0.5], [3.0, 3.0]]), box, 0.05).tolist() == \
        [True, False]
    assert points_near_boxes(near, np.vstack([box, box + 5]), 0.05).tolist() == [True]
    assert points_near_boxes(np.zeros((0, 2)), box, 0.05).tolist() == []
    assert points_near_boxes(near, box[:0], 0.05).tolist() == [False]


def test_a_point_exactly_tol_from_a_box_is_near_it() -> None:
    """Within tol is inclusive, as the metrics define it: a point exactly tol away (an exact
    distance here) is near."""
    box = np.array([[0.0, 0.0, 1.0, 1.0]])
    points = np.array([[1.5, 0.5], [0.5, -0.5], [1.5, 1.5], [np.nextafter(1.5, 2.0), 0.5]])
    assert points_near_boxes(points, box, 0.5).tolist() == [True, True, False, False]


def test_point_box_distances_is_the_nearest_box_on_grid_coordinates() -> None:
    """On a 0.5 m lattice many distances are exact (0, 0.5, 1.0, ...): the nearest box still
    wins over one found first at any such distance (an early exit must be at 0 only)."""
    lattice = np.arange(-2, 6.5, 0.5)
    points = np.array([(x, y) for x in lattice for y in lattice])
    boxes = np.array([[1.0, 0.0, 2.0, 1.0], [0.5, 0.0, 0.6, 1.0], [3.0, 3.0, 3.5, 4.0],
                      [-1.0, 4.0, 0.0, 4.5]])
    naive = np.array([min(math.hypot(max(b[0] - x, 0, x - b[2]), max(b[1] - y, 0, y - b[3]))
                          for b in boxes) for x, y in points])
    assert np.array_equal(point_box_distances(points, boxes), naive)
    assert (point_box_distances(points, boxes[:0]) == np.inf).all()


@pytest.mark.parametrize("aperture_deg", [360.0, 180.0, 30.0, -180.0, 400.0, 365.0])
def test_beam_kernel_equals_its_definition(aperture_deg: float) -> None:
    """Each box tests only its angular window of beams: the same answers as every beam
    against every box, for full, half and narrow scans, clockwise ones (negative increment)
    and sensors inside boxes included; boxes out past the longest beam (which the kernel leaves
    out before any beam) and about as far (which it must keep) too."""
    rng = np.random.default_rng(0)
    for _ in range(100):
        n = 90
        r = np.where(rng.random(n) < 0.3, np.inf, rng.uniform(0.1, 4, n))
        aperture = math.radians(aperture_deg)
        inc = aperture / n if aperture_deg == 360 else aperture / (n - 1)
        scan = Scan(0, r, -aperture / 2, inc, 0.0, 4.0, "laser")
        pose = Pose2D(float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)),
                      float(rng.uniform(-4, 4)))
        corner = np.concatenate([rng.uniform(-3, 3, (30, 2)), rng.uniform(-9, 9, (20, 2))])
        fars = np.column_stack([corner, corner + rng.uniform(0, 0.6, (50, 2))])
        a = pose.theta + scan.angles_rad
        d = np.stack([np.cos(a), np.sin(a)], 1)
        o = np.broadcast_to([pose.x, pose.y], d.shape)
        hit = np.isfinite(r) & (r <= 4.0)
        free = np.where(hit, r - 0.05, 4.0)
        crossing = ray_box_distance(o, d, fars) < free
        points = np.ascontiguousarray(o[hit] + r[hit, None] * d[hit])
        expected = {"beam_contradiction": crossing[hit & (free > 0)].mean(),
                    "hit_coverage": points_near_boxes(points, fars, 0.05).mean()}
        got = beam_metrics(fars, scan, pose, 0.05)
        assert {k: got[k] for k in expected} == expected


def test_phantoms_are_fars_far_from_everything() -> None:
    bounds = (0.0, 0.0, 5.0, 5.0)
    obstacles = np.array([[1.0, 1.0, 2.0, 2.0]])
    fars = np.array([[2.01, 1.2, 2.1, 1.3],   # touching the obstacle (within tol)
                     [0.0, 3.0, 0.03, 3.5],   # on the west wall
                     [3.0, 3.0, 3.2, 3.2]])   # in free space: a phantom
    assert phantom_count(fars, obstacles, bounds, 0.05) == 1


def test_a_far_exactly_tol_from_a_wall_or_an_obstacle_is_no_phantom() -> None:
    """Distances of exactly tol count as near (the docs: "farther than tol" is a phantom),
    to a wall and to an obstacle alike; a hair farther is a phantom. Binary-exact numbers."""
    bounds, obstacles, tol = (0.0, 0.0, 8.0, 8.0), np.array([[4.0, 4.0, 5.0, 5.0]]), 0.25
    walls = np.array([[0.25, 2.0, 1.0, 3.0], [2.0, 0.25, 3.0, 1.0], [7.0, 2.0, 7.75, 3.0],
                      [2.0, 7.0, 3.0, 7.75]])
    beside = np.array([[5.25, 4.5, 6.0, 4.75], [4.5, 5.25, 4.75, 6.0], [3.0, 4.5, 3.75, 4.75]])
    for fars in (walls, beside):
        assert phantom_count(fars, obstacles, bounds, tol) == 0
        assert phantom_count(fars, obstacles, bounds, np.nextafter(tol, 0)) == len(fars)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), tol=st.floats(0.0, 0.4))
def test_phantoms_equal_a_shapely_reference(seed: int, tol: float) -> None:
    """phantom_count on random FARs of every aspect (thin, wide, tall) inside bounds whose
    sides all differ, against shapely's distances: a FAR is a phantom when it is farther than
    tol from every obstacle and from the bounds' ring."""
    import shapely

    rng = np.random.default_rng(seed)
    bounds = (0.3, -0.2, 6.1, 4.9)
    corner = rng.uniform((0.3, -0.2), (5.0, 4.0), (40, 2))
    sides = rng.uniform(0, 1.0, (40, 2)) ** rng.choice([1, 4], (40, 2))  # often thin
    fars = np.column_stack([corner, np.minimum(corner + sides, (6.1, 4.9))])
    corner = rng.uniform((0.3, -0.2), (5.0, 4.0), (4, 2))
    obstacles = np.column_stack([corner, corner + rng.uniform(0.05, 1.0, (4, 2))])
    ring = shapely.box(*bounds).exterior
    expected = sum(
        ring.distance(far) > tol and all(shapely.box(*o).distance(far) > tol for o in obstacles)
        for far in shapely.box(*fars.T))
    assert phantom_count(fars, obstacles, bounds, tol) == expected


def _beam(range_m: float, angle: float = 0.0, range_max: float = 8.0) -> Scan:
    """A scan of one beam at ``angle`` in the sensor frame."""
    return Scan(0, np.array([range_m]), angle, 0.01, 0.0, range_max, "laser")


def test_ground_truth_files_points_by_surface_and_forgets_readded_ids() -> None:
    truth = GroundTruth((0.0, 0.0, 5.0, 5.0))
    truth.apply(WorldUpdate(0, {"box": (2.0, 1.5, 3.0, 3.5)}, ()))
    scan = Scan(0, np.array([1.0, 1.0, np.inf]), -0.01, 0.01, 0.0, 4.0, "laser")
    truth.observe(scan, Pose2D(1.0, 2.5, 0.0))
    assert len(truth.surface_points("present")) == 2
    truth.apply(WorldUpdate(1, {}, ("box",)))
    assert len(truth.surface_points("present")) == 0
    assert np.allclose(truth.surface_points("removed")[:, 0], 2.0, atol=0.01)
    truth.apply(WorldUpdate(2, {"box": (2.0, 1.5, 3.0, 3.5)}, ()))
    assert len(truth.surface_points("present")) == 0 == len(truth.surface_points("removed"))


def test_a_return_is_a_surface_point_only_within_the_documented_tolerance_of_it() -> None:
    """docs/metrics.md: a return is filed under the surface it lies within tol = 0.05 m of
    (GroundTruth's default): 0.04 m in front of a face it is, 0.06 m it is not (and the walls
    are metres away)."""
    truth = GroundTruth((0.0, 0.0, 5.0, 5.0))
    truth.apply(WorldUpdate(0, {"box": (2.0, 1.5, 3.0, 3.5)}, ()))
    for ranges, filed in (([0.96], 1), ([0.94], 0)):
        scan = Scan(0, np.array(ranges), 0.0, 0.01, 0.0, 4.0, "laser")
        before = len(truth.surface_points("present"))
        truth.observe(scan, Pose2D(1.0, 2.5, 0.0))
        assert len(truth.surface_points("present")) - before == filed


@pytest.mark.parametrize("shift", [(0.0, 0.0), (500_000.0, 4_649_776.0), (-2e7, 3e6)])
def test_surface_points_are_the_returns_cells_in_a_world_of_negative_coordinates(
        shift: tuple) -> None:
    """Each observed return is filed as its cell (round(p / quantum)) and given back as that
    cell's point exactly, in a world lying wholly at negative x and y (cells below zero are
    offset into the key's unsigned field, and every bit of both fields is kept), and in the
    same world moved far from the origin, as in UTM coordinates (a key's 24-bit cells once
    wrapped there: the points came back kilometres away)."""
    from pafart_tools.geometry import cast_rays

    dx, dy = shift
    bounds = (-9.3 + dx, -7.1 + dy, -2.2 + dx, -0.4 + dy)
    truth = GroundTruth(bounds)
    truth.apply(WorldUpdate(0, {"box": (-6.0 + dx, -5.0 + dy, -5.1 + dx, -3.3 + dy)}, ()))
    sensor = Pose2D(-3.7 + dx, -2.9 + dy, 0.4)
    scan = Scan(0, np.zeros(360), -math.pi, 2 * math.pi / 360, 0.0, 8.0, "laser")
    scan = scan._replace(ranges_m=cast_rays(
        np.array([[sensor.x, sensor.y]]), sensor.theta + scan.angles_rad[None, :],
        np.array([truth.present["box"]]), bounds, 8.0)[0])
    truth.observe(scan, sensor)
    hit = np.isfinite(scan.ranges_m)
    angles = sensor.theta + scan.angles_rad[hit]
    points = np.column_stack([sensor.x + scan.ranges_m[hit] * np.cos(angles),
                              sensor.y + scan.ranges_m[hit] * np.sin(angles)])
    cells = np.unique(np.round(points / truth.quantum), axis=0)
    got = truth.surface_points("present")
    assert len(cells) > 300 and len(got) == len(cells)
    assert np.array_equal(np.unique(got, axis=0), cells * truth.quantum)


def test_returns_seen_before_any_world_update_are_filed_under_the_walls() -> None:
    """A log's first scan may come before its first world update: its returns on the walls
    are walls' points (and a later obstacle does not take them)."""
    truth = GroundTruth((0.0, 0.0, 5.0, 5.0))
    scan = Scan(0, np.array([4.0, 4.0, np.inf]), -0.01, 0.01, 0.0, 4.5, "laser")
    truth.observe(scan, Pose2D(1.0, 2.5, 0.0))  # the east wall, 4 m away
    truth.apply(WorldUpdate(1, {"box": (2.0, 1.5, 3.0, 3.5)}, ()))
    truth.apply(WorldUpdate(2, {}, ("box",)))
    assert len(truth.surface_points("removed")) == 0
    present = truth.surface_points("present")
    assert len(present) == 2 and np.allclose(present[:, 0], 5.0, atol=0.01)


def test_each_obstacle_files_its_points_apart_from_the_others_and_the_walls() -> None:
    """Two obstacles and a wall, each seen by one beam: removing one moves its points alone
    to "removed" (its label is its own, not another's or the walls')."""
    truth = GroundTruth((0.0, 0.0, 6.0, 6.0))
    truth.apply(WorldUpdate(0, {"a": (2.0, 0.5, 3.0, 1.5), "b": (2.0, 4.5, 3.0, 5.5)}, ()))
    sensor = Pose2D(1.0, 3.0, 0.0)
    beams = [(-math.atan2(2.0, 1.0), math.hypot(1.0, 2.0)), (0.0, 5.0),
             (math.atan2(2.0, 1.0), math.hypot(1.0, 2.0))]  # to a, the east wall, to b
    for angle, r in beams:
        truth.observe(_beam(r, angle), sensor)
    truth.apply(WorldUpdate(1, {}, ("b",)))
    removed, present = truth.surface_points("removed"), truth.surface_points("present")
    np.testing.assert_allclose(removed, [[2.0, 5.0]], atol=0.011)
    assert len(present) == 2
    np.testing.assert_allclose(present[np.argsort(present[:, 1])], [[2.0, 1.0], [6.0, 3.0]],
                               atol=0.011)


def test_thousands_of_surface_cells_are_kept_exactly_as_the_set_grows() -> None:
    """Scans of a 60 m hall from many places file ~9,000 distinct wall cells: the key set
    grows (its table doubles, the key list is half the table) and keeps each cell once, in the
    order first seen, decoded back exactly; asking for a third kind of point is refused."""
    from pafart_tools.geometry import cast_rays

    bounds = (0.0, 0.0, 60.0, 60.0)
    truth = GroundTruth(bounds)
    rng = np.random.default_rng(5)
    scan = Scan(0, np.zeros(360), -math.pi, 2 * math.pi / 360, 0.0, 80.0, "laser")
    seen = []
    for x, y, theta in rng.uniform((5, 5, -3), (55, 55, 3), (30, 3)):
        sensor = Pose2D(x, y, theta)
        angles = sensor.theta + scan.angles_rad
        ranges = cast_rays(np.array([[x, y]]), angles[None, :], np.empty((0, 4)), bounds,
                           80.0)[0]
        truth.observe(scan._replace(ranges_m=ranges), sensor)
        points = np.column_stack([x + ranges * np.cos(angles), y + ranges * np.sin(angles)])
        seen += [tuple(c) for c in np.round(points / truth.quantum).tolist()]
    cells = np.array(list(dict.fromkeys(seen)))  # distinct, in the order first seen
    assert len(cells) > 8000
    assert np.array_equal(truth.surface_points("present"), cells * truth.quantum)
    with pytest.raises(ValueError, match=r"^which must be 'present' or 'removed', got 'gone'$"):
        truth.surface_points("gone")


def test_a_return_off_the_surface_lattice_is_not_filed() -> None:
    """A return outside the world is filed under the walls it lies beyond, but one 10,000 km
    away (a hostile log: no laser reaches that far) lies off the lattice of cells and is left
    out, where its cell once wrapped and came back as a point somewhere else."""
    truth = GroundTruth((0.0, 0.0, 5.0, 5.0))
    ranges = np.array([4.0, 104.0, 1e7])  # the east wall, 100 m past it, 10,000 km past it
    truth.observe(Scan(0, ranges, 0.0, 0.0, 0.0, np.inf, "laser"), Pose2D(1.0, 2.5, 0.0))
    np.testing.assert_allclose(truth.surface_points("present"), [[5.0, 2.5], [105.0, 2.5]])


def test_the_lattice_of_cells_ends_where_documented_on_every_side() -> None:
    """Cells of 1 m around a world centred on the origin run from −2²³ to 2²³ − 1 on each
    axis: returns on the first and last cell of either axis are filed (under the walls they
    lie beyond), those one cell further are left out."""
    truth = GroundTruth((-5.0, -5.0, 5.0, 5.0), quantum=1.0)
    edge = 2.0**23
    scan = Scan(0, np.array([edge - 1, edge - 1, edge, edge]), 0.0, math.pi / 2, 0.0, np.inf,
                "laser")  # east, north, west, south
    truth.observe(scan, Pose2D(0.0, 0.0, 0.0))
    truth.observe(scan._replace(ranges_m=scan.ranges_m + 1), Pose2D(0.0, 0.0, 0.0))
    np.testing.assert_array_equal(truth.surface_points("present"),
                                  [[edge - 1, 0.0], [0.0, edge - 1], [-edge, 0.0], [0.0, -edge]])


def test_returns_on_every_wall_of_a_world_off_the_origin_are_the_walls_points() -> None:
    """A world whose corners are no zeros, seen by a scan that starts at no symmetric angle:
    each return on each of the four walls is a walls' point, at its own cell."""
    from pafart_tools.geometry import cast_rays

    bounds = (2.0, 1.0, 9.0, 6.0)
    truth = GroundTruth(bounds)
    sensor = Pose2D(5.5, 3.5, 0.3)
    scan = Scan(0, np.zeros(8), 0.2, 2 * math.pi / 8, 0.0, 8.0, "laser")
    angles = sensor.theta + scan.angles_rad
    ranges = cast_rays(np.array([[sensor.x, sensor.y]]), angles[None, :], np.empty((0, 4)),
                       bounds, 8.0)[0]
    truth.observe(scan._replace(ranges_m=ranges), sensor)
    points = np.column_stack([sensor.x + ranges * np.cos(angles),
                              sensor.y + ranges * np.sin(angles)])
    on = [np.isclose(points[:, 0], 2.0), np.isclose(points[:, 1], 1.0),
          np.isclose(points[:, 0], 9.0), np.isclose(points[:, 1], 6.0)]
    assert all(wall.any() for wall in on)
    assert np.array_equal(np.unique(truth.surface_points("present"), axis=0),
                          np.unique(np.round(points / truth.quantum), axis=0) * truth.quantum)


def test_a_return_exactly_tol_from_a_wall_is_its_point() -> None:
    """"Within tol" includes tol: a return 0.25 m in front of the east wall, with tol 0.25
    (both exact in binary), is the wall's point."""
    truth = GroundTruth((0.0, 0.0, 5.0, 5.0), tol=0.25)
    truth.observe(_beam(3.75), Pose2D(1.0, 2.5, 0.0))
    np.testing.assert_allclose(truth.surface_points("present"), [[4.75, 2.5]])
    kept, _ = truth.near_map(np.array([[4.4, 2.4, 4.5, 2.6], [1.0, 1.0, 2.0, 2.0]]))
    assert kept.tolist() == [True]  # the one point, 0.25 m from the first box


def test_a_reading_beyond_range_max_is_no_surface_point() -> None:
    """A no-return that a driver reports as a number past range_max (here 4 m, on the east
    wall, from a 3 m laser) is no return: it files nothing; one at range_max does."""
    truth = GroundTruth((0.0, 0.0, 5.0, 5.0))
    truth.observe(_beam(4.0, range_max=3.0), Pose2D(1.0, 2.5, 0.0))
    assert len(truth.surface_points("present")) == 0
    truth.observe(_beam(3.0, range_max=3.0), Pose2D(2.0, 2.5, 0.0))
    np.testing.assert_allclose(truth.surface_points("present"), [[5.0, 2.5]])


@pytest.mark.parametrize(("bounds", "quantum", "message"), [
    ((0.0, 0.0, 84_000.0, 10.0), 0.01, "span more than the 83886 m that surface cells of 0.01 m "
     "hold"),
    ((0.0, 0.0, 2.0**23, 10.0), 1.0, "span more than the 8388607 m that surface cells of 1 m "
     "hold"),
    ((1e15, 0.0, 1e15 + 10.0, 10.0), 0.01, "lie too far from the origin for surface cells of "
     "0.01 m"),
    ((2.0**52 - 5, 0.0, 2.0**52 + 5, 10.0), 1.0, "lie too far from the origin for surface cells "
     "of 1 m"),
])
def test_a_world_its_surface_cells_cannot_hold_is_refused(bounds: tuple, quantum: float,
                                                          message: str) -> None:
    """Refused from 2²³ cells of span (an axis's cells hold twice that, counted from the
    centre: the limit keeps a margin for returns beyond the walls) and from a centre 2⁵² cells
    out (where a float no longer holds half a cell); the message says the limit."""
    with pytest.raises(ValueError) as refusal:
        GroundTruth(bounds, quantum=quantum)
    assert str(refusal.value) == f"world bounds {list(bounds)} {message}"


@pytest.mark.parametrize("bounds", [(0.0, 0.0, 2.0**23 - 1, 10.0),
                                    (2.0**52 - 16, 0.0, 2.0**52 - 6, 10.0)])
def test_a_world_just_inside_what_surface_cells_hold_is_kept(bounds: tuple) -> None:
    """Just inside either limit (a span one cell under 2²³ cells, a centre 11 cells inside
    2⁵²), the world is held: a return on its east wall is that wall's point, exactly."""
    truth = GroundTruth(bounds, quantum=1.0)
    x0, _, x1, _ = bounds
    truth.observe(_beam(x1 - x0 - 1.0, range_max=2.0**24), Pose2D(x0 + 1.0, 5.0, 0.0))
    np.testing.assert_array_equal(truth.surface_points("present"), [[x1, 5.0]])


def test_more_obstacle_ids_than_a_surface_label_holds_are_refused() -> None:
    """A key keeps 15 bits for the label: the 32,767th distinct id is filed, the next is
    refused (it would turn the key negative and file its points under another surface) with
    the whole of its update, and an id added again after its removal needs no new label."""
    truth = GroundTruth((0.0, 0.0, 5.0, 5.0))
    ids = {f"o{k}": (1.0, 1.0, 1.1, 1.1) for k in range(2**15 - 1)}
    truth.apply(WorldUpdate(0, ids, ()))
    truth.apply(WorldUpdate(1, {}, ("o7",)))
    truth.apply(WorldUpdate(2, {"o7": (2.0, 2.0, 2.1, 2.1)}, ()))
    refusal = r"^more than 32767 distinct obstacle ids: a surface label has 15 bits$"
    with pytest.raises(LabelsExhausted, match=refusal):
        truth.apply(WorldUpdate(3, {"o8": (3.0, 3.0, 3.1, 3.1), "one more": (3.0, 3.0, 3.1, 3.1)},
                                ("o9",)))
    assert "o9" in truth.present and truth.present["o8"] == (1.0, 1.0, 1.1, 1.1)  # unchanged


@pytest.mark.parametrize("oid", ["__walls__", "", "walls", "0"])
def test_an_obstacle_of_any_id_is_not_the_walls(oid: str) -> None:
    """The walls' surface label is no id a log can name: an obstacle called like it (the
    label was once the id "__walls__") is filed, removed and forgotten as itself, and the
    walls' points stay present."""
    truth = GroundTruth((0.0, 0.0, 5.0, 5.0))
    truth.apply(WorldUpdate(0, {oid: (2.0, 1.5, 3.0, 3.5)}, ()))
    scan = Scan(0, np.array([1.0, 1.0, np.inf]), -0.01, 0.01, 0.0, 4.0, "laser")
    truth.observe(scan, Pose2D(1.0, 2.5, 0.0))
    truth.observe(scan._replace(ranges_m=np.array([4.0, 4.0, np.inf])),
                  Pose2D(1.0, 4.0, 0.0))  # the east wall, 4 m away
    assert len(truth.surface_points("present")) == 4
    truth.apply(WorldUpdate(1, {}, (oid,)))
    removed, present = truth.surface_points("removed"), truth.surface_points("present")
    assert len(removed) == 2 and np.allclose(removed[:, 0], 2.0, atol=0.01)
    assert len(present) == 2 and np.allclose(present[:, 0], 5.0, atol=0.01)
    truth.apply(WorldUpdate(2, {oid: (2.0, 1.5, 3.0, 3.5)}, ()))  # again: a new object
    assert len(truth.surface_points("removed")) == 0
    assert len(truth.surface_points("present")) == 2


def test_a_point_near_a_far_that_went_and_one_that_stays_is_still_near() -> None:
    """Two FARs over one wall point; the next map keeps one of them: the point is tested
    again against the whole map and stays near (and goes when neither is left)."""
    truth = GroundTruth((0.0, 0.0, 5.0, 5.0))
    truth.observe(_beam(4.0), Pose2D(1.0, 2.5, 0.0))  # the east wall at (5, 2.5)
    both = np.array([[4.9, 2.0, 5.0, 3.0], [4.95, 2.4, 5.0, 2.6]])
    assert truth.near_map(both)[0].tolist() == [True]
    assert truth.near_map(both[1:])[0].tolist() == [True]
    assert truth.near_map(np.array([[1.0, 1.0, 2.0, 2.0]]))[0].tolist() == [False]


def _point_at_a_cell_corner(tol: float = 0.25) -> GroundTruth:
    """One surface point, (3.0, 2.5), on the boundary of two cells of the points' grid (its
    cells are 1 m a side from the world's corner with tol 0.25, 0.25 m with a tol below
    1/16): all exact in binary for a tol of a power of two."""
    truth = GroundTruth((0.0, 0.0, 5.0, 5.0), tol=tol)
    truth.apply(WorldUpdate(0, {"box": (3.0, 2.0, 4.0, 3.0)}, ()))
    truth.observe(_beam(2.0), Pose2D(1.0, 2.5, 0.0))
    assert truth.surface_points("present").tolist() == [[3.0, 2.5]]
    return truth


@pytest.mark.parametrize("tol", [0.25, 2.0**-11])
def test_a_box_exactly_tol_from_a_point_across_a_cell_boundary_comes_and_goes(tol: float
                                                                             ) -> None:
    """A FAR whose edge is exactly tol from the point, in the cell before the point's: when
    it comes the point becomes near, when it goes the point is near nothing (the changed
    box's neighbourhood reaches the point's cell, for a tol above a hair or below)."""
    box, elsewhere = np.array([[2.5, 2.4, 3.0 - tol, 2.6]]), np.array([[0.5, 0.5, 0.6, 0.6]])
    truth = _point_at_a_cell_corner(tol)
    assert truth.near_map(box)[0].tolist() == [True]
    assert truth.near_map(elsewhere)[0].tolist() == [False]
    assert truth.near_map(box)[0].tolist() == [True]


def test_a_point_near_two_fars_that_both_went_is_near_nothing() -> None:
    """Both FARs near the point go at once: it is tested again once, and is near nothing."""
    truth = _point_at_a_cell_corner()
    assert truth.near_map(np.array([[2.5, 2.4, 2.75, 2.6], [3.1, 2.4, 3.2, 2.6]]))[0].tolist() \
        == [True]
    assert truth.near_map(np.array([[0.5, 0.5, 0.6, 0.6]]))[0].tolist() == [False]


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), steps=st.integers(1, 25),
       bounds=st.sampled_from([(-3.0, -3.0, 3.0, 3.0), (-6.0, -1.5, 6.0, 1.5),
                               (-3.0, -0.1, 3.0, 0.1), (-0.1, -3.0, 0.1, 3.0)]))
def test_nearness_kept_between_maps_equals_testing_every_point(seed: int, steps: int,
                                                               bounds: tuple) -> None:
    """Maps that keep, lose, regain and duplicate boxes (-0.0 beside 0.0), points observed
    between them, objects removed and an id added again (which forgets its points), in a
    square world, a wide one and ones thinner than a cell of the points' grid: after every
    step, near_map gives what points_near_boxes gives for every point."""
    rng = np.random.default_rng(seed)
    truth = GroundTruth(bounds)
    corners = rng.uniform(-2, 1, (4, 2))
    objects = {f"o{k}": (x, y, x + rng.uniform(0.1, 1), y + rng.uniform(0.1, 1))
               for k, (x, y) in enumerate(corners.tolist())}
    corner = np.round(rng.uniform(-3, 2.5, (10, 2)), 1)
    pool = np.column_stack([corner, corner + rng.choice([0.0, 0.05, 0.3, 1.0], (10, 2))])
    pool[0, 0] = -0.0
    pool[1] = [0.0, pool[1, 1], 0.0, pool[1, 3]]
    scan = Scan(0, np.ones(90), -math.pi, 2 * math.pi / 90, 0.0, 4.0, "laser")
    for _ in range(steps):
        move = rng.integers(0, 4)
        if move == 0:
            oid = str(rng.choice(list(objects)))
            gone = (oid,) if oid in truth.present and rng.random() < 0.5 else ()
            truth.apply(WorldUpdate(0, {} if gone else {oid: objects[oid]}, gone))
        elif move == 1:
            ranges = rng.uniform(0.2, 4.0, 90)
            truth.observe(scan._replace(ranges_m=ranges),
                          Pose2D(*rng.uniform(-1, 1, 2), float(rng.uniform(-3, 3))))
        fars = pool[rng.integers(0, len(pool), rng.integers(0, 12))]
        kept, gone = truth.near_map(fars)
        assert np.array_equal(kept, points_near_boxes(truth.surface_points("present"), fars,
                                                      truth.tol))
        assert np.array_equal(gone, points_near_boxes(truth.surface_points("removed"), fars,
                                                      truth.tol))


def _four_walls_and_a_removed_box() -> GroundTruth:
    """A truth that saw one point on each of four walls (E, N, W, S) and two on a box that
    was then removed (its west and south faces)."""
    truth = GroundTruth((0.0, 0.0, 10.0, 10.0))
    truth.apply(WorldUpdate(0, {"gone": (7.0, 7.0, 8.0, 8.0)}, ()))
    for k in range(4):
        truth.observe(_beam(5.0), Pose2D(5.0, 5.0, k * math.pi / 2))
    truth.observe(_beam(2.0), Pose2D(5.0, 7.5, 0.0))
    truth.observe(_beam(2.0), Pose2D(7.5, 5.0, math.pi / 2))
    truth.apply(WorldUpdate(1, {}, ("gone",)))
    assert len(truth.surface_points("present")) == 4
    assert len(truth.surface_points("removed")) == 2
    return truth


_EAST, _NORTH = (9.9, 4.9, 10.0, 5.1), (4.9, 9.9, 5.1, 10.0)
_WEST, _SOUTH = (0.0, 4.9, 0.1, 5.1), (4.9, 0.0, 5.1, 0.1)
_GONE_WEST, _GONE_SOUTH = (6.9, 7.4, 7.0, 7.6), (7.4, 6.9, 7.6, 7.0)


@pytest.mark.parametrize(("fars", "preservation", "rejection", "f1"), [
    ([_EAST, _GONE_WEST], 0.25, 0.5, 2 * 0.25 * 0.5 / 0.75),  # P < R, P + R < 1
    ([_EAST, _NORTH, _WEST], 0.75, 1.0, 2 * 0.75 / 1.75),
    ([_EAST, _NORTH, _WEST, _SOUTH, _GONE_WEST, _GONE_SOUTH], 1.0, 0.0, 0.0),
    ([], 0.0, 1.0, 0.0),
    ([_GONE_WEST, _GONE_SOUTH], 0.0, 0.0, 0.0),  # neither: F1 0, not 0/0
])
def test_preservation_rejection_and_f1_are_the_documented_shares(
        fars: list, preservation: float, rejection: float, f1: float) -> None:
    """docs/metrics.md: preservation, the share of the present surface points within tol of
    the map; rejection, the share of the removed ones not within it; map_f1, 2·P·R/(P + R)."""
    truth, fars = _four_walls_and_a_removed_box(), np.array(fars).reshape(-1, 4)
    got = map_metrics(fars, truth, 0.25)
    assert (got["preservation"], got["rejection"]) == (preservation, rejection)
    assert got["map_f1"] == pytest.approx(f1, rel=1e-15, abs=0)
    # and the area metrics with the gap given and none, the phantoms at the truth's tol
    obstacles = truth.boxes()
    assert got["false_occupied_area"] == false_occupied_area(fars, obstacles, truth.bounds, 0.25)
    assert got["false_occupied_area_raw"] == false_occupied_area(fars, obstacles, truth.bounds,
                                                                 0.0)
    assert got["phantom_fars"] == phantom_count(fars, obstacles, truth.bounds, truth.tol)


def test_f1_is_preservation_before_anything_was_removed_and_nan_shares_of_nothing() -> None:
    """No removed surface seen: rejection NaN and map_f1 = preservation; no present surface
    seen: preservation NaN, and so map_f1."""
    truth = GroundTruth((0.0, 0.0, 10.0, 10.0))
    for k in range(4):
        truth.observe(_beam(5.0), Pose2D(5.0, 5.0, k * math.pi / 2))
    got = map_metrics(np.array([_EAST, _NORTH]), truth, 0.25)
    assert got["preservation"] == 0.5 == got["map_f1"] and math.isnan(got["rejection"])

    nothing = GroundTruth((0.0, 0.0, 10.0, 10.0))
    got = map_metrics(np.array([_EAST]), nothing, 0.25)
    assert math.isnan(got["preservation"]) and math.isnan(got["rejection"])

    only_removed = GroundTruth((0.0, 0.0, 10.0, 10.0))  # saw a box only, which then went
    only_removed.apply(WorldUpdate(0, {"gone": (7.0, 7.0, 8.0, 8.0)}, ()))
    only_removed.observe(_beam(2.0), Pose2D(5.0, 7.5, 0.0))
    only_removed.apply(WorldUpdate(1, {}, ("gone",)))
    got = map_metrics(np.array([_EAST]), only_removed, 0.25)
    assert got["rejection"] == 1.0 and math.isnan(got["preservation"])
    assert math.isnan(got["map_f1"])  # 2·P·R/(P + R) with P unknown, not a worst score of 0


def test_the_worked_example_of_docs_metrics() -> None:
    """docs/metrics.md: one obstacle, one FAR reaching 0.5 m past its top, g = 0.25 m."""
    far, obstacle, bounds = np.array([[1, 1, 2, 2.5]]), np.array([[1.0, 1, 2, 2]]), (0, 0, 4, 4)
    assert false_occupied_area(far, obstacle, bounds, 0.25) == pytest.approx(0.75, abs=1e-12)
    assert false_occupied_area(far, obstacle, bounds, 0.0) == pytest.approx(0.5, abs=1e-12)
    assert phantom_count(far, obstacle, bounds, 0.05) == 0


def test_a_scan_of_one_direction_is_judged_on_its_beam() -> None:
    """A scan whose beams share one angle (increment 0, as the log contract allows): the beam
    crosses the FAR on its free part, and 1 m of its 3 − tol m lies inside it."""
    scan = Scan(0, np.array([3.0]), 0.0, 0.0, 0.0, 8.0, "laser")
    got = beam_metrics(np.array([[1.0, -0.5, 2.0, 0.5]]), scan, Pose2D(0.0, 0.0, 0.0), 0.05)
    assert (got["beam_contradiction"], got["hit_coverage"]) == (1.0, 0.0)
    assert got["free_intrusion"] == pytest.approx(1.0 / 2.95, rel=1e-12)


@pytest.mark.parametrize(("sensor", "heading"), [((1.0, 0.0), math.pi), ((2.25, 0.0), 0.0),
                                                 ((1.5, -1.25), -math.pi / 2),
                                                 ((1.5, 1.25), math.pi / 2)])
def test_a_return_at_a_sensor_exactly_tol_from_a_far_is_within_tol(sensor: tuple,
                                                                   heading: float) -> None:
    """The sensor exactly tol from a side of the FAR (each in turn, exact in binary) and a
    return of range 0 on a beam pointing away: the return is within tol of the FAR."""
    scan = Scan(0, np.array([0.0]), 0.0, 0.01, 0.0, 8.0, "laser")
    got = beam_metrics(np.array([[1.25, -1.0, 2.0, 1.0]]), scan, Pose2D(*sensor, heading), 0.25)
    assert got["hit_coverage"] == 1.0


@pytest.mark.parametrize(("far", "tol"), [((1.25, -1.0, 2.0, 1.0), 0.25),
                                         ((1.0, -0.5, 3.0, 0.5), 0.25),
                                         ((0.5, 0.0, 1.5, 1.0), 0.125)])
def test_a_beam_along_the_edge_of_a_far_grown_by_tol_is_judged(far: tuple, tol: float) -> None:
    """A 360-beam scan whose first beam runs exactly along the top edge of the FAR grown by
    tol (the box's last direction from the sensor): its return over the FAR, exactly tol from
    it (all exact in binary), is within tol."""
    x0, _, x1, y1 = far
    ranges = np.full(360, np.inf)
    ranges[0] = (x0 + x1) / 2
    scan = Scan(0, ranges, 0.0, 2 * math.pi / 360, 0.0, 8.0, "laser")
    got = beam_metrics(np.array([far]), scan, Pose2D(0.0, y1 + tol, 0.0), tol)
    assert got["hit_coverage"] == 1.0


def test_a_reading_at_range_max_is_a_return_and_one_beyond_it_is_not() -> None:
    """A beam through a FAR, its reading exactly range_max: a return (its free part crosses
    the FAR, the hit is judged); a finite reading past range_max is a no-return, left out of
    both, like the ground truth's surface points."""
    far, sensor = np.array([[1.0, -0.5, 2.0, 0.5]]), Pose2D(0.0, 0.0, 0.0)
    at = beam_metrics(far, _beam(4.0, range_max=4.0), sensor, 0.05)
    assert (at["beam_contradiction"], at["hit_coverage"]) == (1.0, 0.0)
    assert at["free_intrusion"] == pytest.approx(1.0 / 3.95, rel=1e-12)  # free to r - tol
    beyond = beam_metrics(far, _beam(4.5, range_max=4.0), sensor, 0.05)
    assert math.isnan(beyond["beam_contradiction"]) and math.isnan(beyond["hit_coverage"])
    assert beyond["free_intrusion"] == pytest.approx(1.0 / 8.0, rel=1e-12)  # free to reach


def test_a_free_part_that_ends_where_a_far_begins_does_not_cross_it() -> None:
    """The free part is [0, r − tol]: ending exactly on the FAR's near side (2.25 − 0.25 = 2,
    exact in binary) it touches the FAR but does not cross it; a hair longer, it does."""
    far, sensor = np.array([[2.0, -0.5, 3.0, 0.5]]), Pose2D(0.0, 0.0, 0.0)
    assert beam_metrics(far, _beam(2.25), sensor, 0.25)["beam_contradiction"] == 0.0
    assert beam_metrics(far, _beam(2.25 + 1e-9), sensor, 0.25)["beam_contradiction"] == 1.0


@pytest.mark.parametrize(("sensor_y", "far", "inside"), [
    (-0.5, (1.0, -0.5, 2.0, 0.5), 1.0),  # along the bottom edge: in the closed box
    (0.5, (1.0, -0.5, 2.0, 0.5), 1.0),  # along the top edge
    (0.0, (1.0, -1.0, 2.0, -1e-3), 0.0),  # a hair above the box, within the window's slack
    (0.0, (0.5, -1.0, 2.0, -1e-3), 0.0),  # the same from nearer its near side
])
def test_free_intrusion_of_a_beam_parallel_to_a_far_edge(sensor_y: float, far: tuple,
                                                         inside: float) -> None:
    """A beam along +x (its y step exactly 0): on the line of a FAR's edge its free part runs
    inside the closed FAR for the FAR's width; beside the FAR, not at all."""
    got = beam_metrics(np.array([far]), _beam(3.0), Pose2D(0.0, sensor_y, 0.0), 0.05)
    assert got["free_intrusion"] == pytest.approx(inside / 2.95, rel=1e-12, abs=0)


@pytest.mark.parametrize(("short", "tol"), [(0.02, 0.05), (0.25, 0.25)])
def test_a_beam_with_no_free_part_is_left_out_of_beam_contradiction(short: float,
                                                                   tol: float) -> None:
    """Of two returns, one crossing a FAR and one no farther than tol (no free part to
    judge, exactly tol included): the contradiction is the first's alone."""
    scan = Scan(0, np.array([3.0, short]), 0.0, math.pi / 2, 0.0, 8.0, "laser")
    got = beam_metrics(np.array([[1.0, -0.5, 2.0, 0.5]]), scan, Pose2D(0.0, 0.0, 0.0), tol)
    assert got["beam_contradiction"] == 1.0


def test_readings_below_range_min_are_no_measurement_in_the_beam_metrics() -> None:
    """REP 117: a reading below range_min is no measurement and counts in none of the three.
    East, a return at 3 m just past the FAR (explained, its free part crosses it); north, a
    reading of 0.3 m under a range_min of 0.5 (a return, it would halve hit_coverage and add
    0.25 m of free length that crosses nothing). A reading exactly at range_min is a return."""
    far = np.array([[1.0, -0.5, 2.96, 0.5]])
    one = beam_metrics(far, _beam(3.0), Pose2D(0.0, 0.0, 0.0), 0.05)
    scan = Scan(0, np.array([3.0, 0.3]), 0.0, math.pi / 2, 0.5, 8.0, "laser")
    two = beam_metrics(far, scan, Pose2D(0.0, 0.0, 0.0), 0.05)
    assert two == one == {"beam_contradiction": 1.0, "hit_coverage": 1.0,
                          "free_intrusion": pytest.approx(1.95 / 2.95, rel=1e-12)}
    at = beam_metrics(far, scan._replace(range_min=0.3), Pose2D(0.0, 0.0, 0.0), 0.05)
    assert at == {"beam_contradiction": 0.5, "hit_coverage": 0.5,
                  "free_intrusion": pytest.approx(1.95 / 3.2, rel=1e-12)}


def test_readings_below_range_min_are_not_observed_surface() -> None:
    """A return filed as surface is a reading in [range_min, range_max]: an obstacle 0.3 m in
    front of the sensor is seen at a range_min of 0.3, not at one of 0.31."""
    for range_min, seen in ((0.31, 0), (0.3, 1)):
        truth = GroundTruth((0.0, 0.0, 5.0, 5.0))
        truth.apply(WorldUpdate(0, {"box": (2.3, 2.0, 3.0, 3.0)}, ()))
        truth.observe(_beam(0.3)._replace(range_min=range_min), Pose2D(2.0, 2.5, 0.0))
        assert len(truth.surface_points("present")) == seen


def test_free_intrusion_of_less_than_a_metre_of_free_beam() -> None:
    """A share of any free length, however short: 0.1 m of the 0.45 m free part."""
    got = beam_metrics(np.array([[0.1, -0.5, 0.2, 0.5]]), _beam(0.5), Pose2D(0.0, 0.0, 0.0),
                       0.05)
    assert got["free_intrusion"] == pytest.approx(0.1 / 0.45, rel=1e-12)


def _free_intrusion_by_shapely(fars, scan, pose, tol, reach) -> float:
    """The brute force: each beam's free segment as a shapely line, its length inside the
    union of the boxes as polygons."""
    from shapely import LineString, box, unary_union

    occupied = unary_union([box(*f) for f in fars])
    inside = total = 0.0
    for r, a in zip(scan.ranges_m, pose.theta + scan.angles_rad, strict=True):
        hit = np.isfinite(r) and r <= scan.range_max
        length = max(r - tol, 0.0) if hit else reach
        if length <= 0:
            continue
        line = LineString([(pose.x, pose.y), (pose.x + length * math.cos(a),
                                              pose.y + length * math.sin(a))])
        total += length
        inside += line.intersection(occupied).length
    return inside / total


@pytest.mark.parametrize("seed", range(6))
def test_free_intrusion_equals_shapely(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 60))
    r = np.where(rng.random(n) < 0.3, np.inf, rng.uniform(0.0, 4.0, n))
    inc = float(rng.choice([-1, 1]) * rng.uniform(0.005, 0.1))
    scan = Scan(0, r, float(rng.uniform(-3, 3)), inc, 0.0, 4.0, "laser")
    pose = Pose2D(*rng.uniform(-1, 1, 2), float(rng.uniform(-4, 4)))
    corner = np.concatenate([rng.uniform(-3, 3, (25, 2)), rng.uniform(-12, 12, (15, 2))])
    fars = np.column_stack([corner, corner + rng.uniform(0.01, 1.5, (40, 2))])  # overlapping;
    got = beam_metrics(fars, scan, pose, 0.05, reach=6.0)["free_intrusion"]  # some out of reach
    assert got == pytest.approx(_free_intrusion_by_shapely(fars, scan, pose, 0.05, 6.0),
                                rel=1e-9, abs=1e-12)


@njit(cache=False)
def _free_intrusion_beam_by_beam(ox, oy, theta, angle_min, inc, ranges, range_min, range_max,
                                 reach, boxes, tol):
    """The kernel as first written, every box tested on every beam: the reference the
    windowed kernel must equal to the bit."""
    n = ranges.shape[0]
    lengths = np.empty(n)
    for k in range(n):
        r = ranges[k]
        if r < range_min:  # no measurement: no free part
            lengths[k] = 0.0
        else:
            lengths[k] = max(r - tol, 0.0) if np.isfinite(r) and r <= range_max else reach
    longest = lengths.max() if n else 0.0
    near = boxes_within(ox, oy, boxes, max(longest, 0.0))
    spans = np.empty((max(near.shape[0], 1), 2))
    inside, total = 0.0, 0.0
    for k in range(n):
        length = lengths[k]
        if length <= 0.0:
            continue
        total += length
        a = theta + (angle_min + inc * k)
        dx, dy = np.cos(a), np.sin(a)
        count = 0
        for b in near:
            lo, hi = 0.0, length
            for axis in range(2):
                o, d = (ox, dx) if axis == 0 else (oy, dy)
                b0, b1 = (boxes[b, 0], boxes[b, 2]) if axis == 0 else (boxes[b, 1], boxes[b, 3])
                if d == 0.0:
                    if o < b0 or o > b1:
                        hi = -1.0
                    continue
                t0, t1 = (b0 - o) / d, (b1 - o) / d
                if t0 > t1:
                    t0, t1 = t1, t0
                lo, hi = max(lo, t0), min(hi, t1)
            if hi > lo:
                spans[count, 0], spans[count, 1] = lo, hi
                count += 1
        if count == 0:
            continue
        order = np.argsort(spans[:count, 0])
        start, end = spans[order[0], 0], spans[order[0], 1]
        for q in range(1, count):
            s0, s1 = spans[order[q], 0], spans[order[q], 1]
            if s0 > end:
                inside += end - start
                start, end = s0, s1
            else:
                end = max(end, s1)
        inside += end - start
    return inside, total


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), beams=st.integers(1, 400),
       aperture=st.sampled_from([0.3, math.pi, 2 * math.pi, 2 * math.pi * 1.02]),
       inside=st.booleans())
def test_free_intrusion_kernel_equals_every_box_on_every_beam(seed: int, beams: int,
                                                              aperture: float,
                                                              inside: bool) -> None:
    """Bit for bit, on scans that wrap (or overlap themselves), clockwise ones, sensors inside
    and on the edge of boxes, boxes straddling the scan's start, thin and point-like boxes."""
    rng = np.random.default_rng(seed)
    inc = float(rng.choice([-1.0, 1.0]) * aperture / beams)
    r = np.where(rng.random(beams) < 0.2, np.inf, rng.uniform(0.0, 5.0, beams))
    pose = Pose2D(*rng.uniform(-1, 1, 2), float(rng.uniform(-4, 4)))
    corner = rng.uniform(-4, 4, (int(rng.integers(0, 40)), 2))
    size = rng.choice([0.0, 1e-9, 0.05, 1.0, 3.0], corner.shape)
    fars = np.column_stack([corner, corner + size])
    if inside:
        fars = np.concatenate([fars, [[pose.x - 0.2, pose.y, pose.x + 0.3, pose.y + 0.5]]])
    args = (pose.x, pose.y, pose.theta, float(rng.uniform(-4, 4)), inc, r,
            float(rng.choice([0.0, 0.5])), 4.0, 6.0,
            np.ascontiguousarray(fars), 0.05)
    assert _free_intrusion_kernel(*args) == _free_intrusion_beam_by_beam(*args)


def test_free_intrusion_worked_example() -> None:
    """docs/metrics.md: two beams from the origin; one returns at 3 m through a FAR 1 m deep,
    one sees nothing (free up to the 4 m reach) and crosses no FAR: (1) / (2.95 + 4)."""
    scan = Scan(0, np.array([3.0, np.inf]), 0.0, math.pi / 2, 0.0, 5.0, "laser")
    fars = np.array([[1.0, -0.5, 2.0, 0.5], [1.5, -0.2, 1.8, 0.2]])  # the second inside the first
    m = beam_metrics(fars, scan, Pose2D(0.0, 0.0, 0.0), 0.05, reach=4.0)
    assert m["free_intrusion"] == pytest.approx(1.0 / 6.95)
    assert m["beam_contradiction"] == 1.0 and m["hit_coverage"] == 0.0
