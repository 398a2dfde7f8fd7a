"""Section V: the predicates against brute force, and Figs. 2 and 5 on hand-made FARs and scans."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from pafart_tools.geometry import (
    largest_inner_subrect,
    laser_triangle,
    rect_inside_triangle,
    rect_slice,
    triangle_contains,
)
from pafart_tools.models import create_model
from pafart_tools.perception import (
    PRUNE,
    SHRINK,
    SPLIT,
    PerceptionParams,
    removal_decisions,
    scan_points,
    sector_beams,
    sensor_pose,
    slice_is_free,
)
from pafart_tools.types import Pose2D, Scan, Step

HALF = math.radians(15)
_coord = st.floats(-3.0, 3.0, allow_nan=False)


def _tri(heading: float = 0.0) -> np.ndarray:
    return laser_triangle(0.0, 0.0, heading, -HALF, HALF, 2.0)


def _barycentric_inside(tri: np.ndarray, p) -> bool:
    (ax, ay), (bx, by), (cx, cy) = tri
    det = (by - cy) * (ax - cx) + (cx - bx) * (ay - cy)
    l1 = ((by - cy) * (p[0] - cx) + (cx - bx) * (p[1] - cy)) / det
    l2 = ((cy - ay) * (p[0] - cx) + (ax - cx) * (p[1] - cy)) / det
    return min(l1, l2, 1 - l1 - l2) >= -1e-9


@settings(max_examples=300, deadline=None)
@given(px=_coord, py=_coord, heading=st.floats(-math.pi, math.pi))
def test_point_in_a_equals_barycentric(px: float, py: float, heading: float) -> None:
    tri = _tri(heading)
    expected = _barycentric_inside(tri, (px, py))
    assume(_edge_margin(tri, (px, py)) > 1e-6)  # away from the edges both must agree exactly
    assert triangle_contains(tri, px, py) == expected


def _edge_margin(tri: np.ndarray, p) -> float:
    """Distance from p to the nearest of the triangle's edge lines."""
    out = math.inf
    for k in range(3):
        (ax, ay), (bx, by) = tri[k], tri[(k + 1) % 3]
        out = min(out, abs((bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax))
                  / math.hypot(bx - ax, by - ay))
    return out


def _rect(x, y, w, h):
    return x, y, x + w, y + h


_rects = st.tuples(st.floats(0.3, 2.2), st.floats(-1.0, 1.0), st.floats(0.0, 0.8),
                   st.floats(0.0, 0.8))


@settings(max_examples=300, deadline=None)
@given(r=_rects)
def test_far_inside_a_equals_sampled_boundary(r) -> None:
    x0, y0, x1, y1 = _rect(*r)
    tri = _tri()
    t = np.linspace(0, 1, 41)
    boundary = np.concatenate([np.stack([x0 + (x1 - x0) * t, np.full_like(t, y0)], 1),
                               np.stack([x0 + (x1 - x0) * t, np.full_like(t, y1)], 1),
                               np.stack([np.full_like(t, x0), y0 + (y1 - y0) * t], 1),
                               np.stack([np.full_like(t, x1), y0 + (y1 - y0) * t], 1)])
    sampled = all(_barycentric_inside(tri, p) for p in boundary)
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    assume(min(_edge_margin(tri, c) for c in corners) > 1e-6)  # tolerances differ on the edge
    assert rect_inside_triangle(tri, x0, y0, x1, y1) == sampled


@settings(max_examples=300, deadline=None)
@given(r=st.tuples(st.floats(0.3, 2.0), st.floats(-1.0, 1.0), st.floats(0.0, 0.5),
                   st.floats(0.0, 0.5)))
def test_gamma_is_the_smallest_slice_holding_the_far(r) -> None:
    x0, y0, x1, y1 = _rect(*r)
    lo, hi, radius = rect_slice(0.0, 0.0, 0.0, x0, y0, x1, y1)
    xs, ys = np.meshgrid(np.linspace(x0, x1, 30), np.linspace(y0, y1, 30))
    angles = np.arctan2(ys, xs)
    dist = np.hypot(xs, ys)
    assert angles.min() >= lo - 1e-12 and angles.max() <= hi + 1e-12
    assert dist.max() <= radius + 1e-12
    # smallest: the extreme corners attain the bounds
    assert math.isclose(angles.min(), lo, abs_tol=1e-12)
    assert math.isclose(angles.max(), hi, abs_tol=1e-12)
    assert math.isclose(dist.max(), radius, abs_tol=1e-12)


@settings(max_examples=300, deadline=None)
@given(r=_rects)
def test_p0_is_inside_a_and_maximal(r) -> None:
    x0, y0, x1, y1 = _rect(*r)
    tri = _tri()
    px0, py0, px1, py1, axis = largest_inner_subrect(tri, x0, y0, x1, y1)
    if axis < 0:
        # no full-height or full-width strip of the FAR lies in A
        for cut in np.linspace(x0, x1, 25):
            assert not (_barycentric_inside(tri, (cut, y0)) and _barycentric_inside(tri,
                                                                                   (cut, y1)))
        return
    assert rect_inside_triangle(tri, px0, py0, px1, py1)
    assert x0 - 1e-12 <= px0 <= px1 <= x1 + 1e-12 and y0 - 1e-12 <= py0 <= py1 <= y1 + 1e-12
    area = (px1 - px0) * (py1 - py0)
    # brute force: the best strip of either orientation found on a fine grid is no larger
    best = 0.0
    for lo in np.linspace(x0, x1, 30):
        for hi in np.linspace(lo, x1, 30):
            if rect_inside_triangle(tri, lo, y0, hi, y1):
                best = max(best, (hi - lo) * (y1 - y0))
    for lo in np.linspace(y0, y1, 30):
        for hi in np.linspace(lo, y1, 30):
            if rect_inside_triangle(tri, x0, lo, x1, hi):
                best = max(best, (x1 - x0) * (hi - lo))
    assert area >= best - 1e-9


# ---- hand-made scans ------------------------------------------------------------------------


def _scan(ranges, aperture_deg: float = 30.0, max_range: float = 2.0) -> Scan:
    ranges = np.asarray(ranges, dtype=np.float64)
    n = len(ranges)
    half = math.radians(aperture_deg) / 2
    return Scan(0, ranges, -half, 2 * half / (n - 1), 0.0, max_range, "laser")


ORIGIN = Pose2D(0.0, 0.0, 0.0)
PARAMS = PerceptionParams(perceptual_range=10.0)


def test_fig2e_far_inside_a_with_free_slice_is_pruned() -> None:
    far = np.array([[1.0, -0.1, 1.2, 0.1]])
    [d] = removal_decisions(far, _scan([np.inf] * 31), ORIGIN, PARAMS)
    assert d.action == PRUNE and d.index == 0


def test_far_with_its_object_still_there_is_kept() -> None:
    far = np.array([[1.0, -0.1, 1.2, 0.1]])
    ranges = np.full(31, np.inf)
    ranges[15] = 1.1  # one return inside Γ
    assert removal_decisions(far, _scan(ranges), ORIGIN, PARAMS) == []


@pytest.mark.parametrize("angle_min_deg", [165.0, -195.0, 525.0])
def test_a_far_behind_the_robot_is_pruned_by_beams_whose_angles_pass_pi(angle_min_deg) -> None:
    """A laser's beam angles may run past ±π (a full-turn scan from angle_min 0, a rear
    mount): beams at 165°..195° (or the same directions named -195°..-165°, 525°..555°) see
    the FAR straight behind the robot as free space, as beams ahead see one in front."""
    behind = np.array([[-1.2, -0.1, -1.0, 0.1]])
    scan = Scan(0, np.full(31, np.inf), math.radians(angle_min_deg), math.radians(1.0), 0.0,
                2.0, "laser")
    [d] = removal_decisions(behind, scan, ORIGIN, PARAMS)
    assert d.action == PRUNE and d.index == 0
    scan.ranges_m[15] = 1.1
    assert removal_decisions(behind, scan, ORIGIN, PARAMS) == []


@pytest.mark.parametrize("sector_deg", [90.0, 120.0])
def test_a_far_near_the_side_of_a_wide_sector_is_pruned(sector_deg: float) -> None:
    """Sectors wider than the paper's 30°: a free FAR 40° off the middle of a 90° or 120°
    sector is still found in it (the sectors' angular prefilter must span the whole sector)."""
    n = int(sector_deg) + 1
    scan = _scan([np.inf] * n, aperture_deg=sector_deg, max_range=4.0)
    params = PerceptionParams(perceptual_range=10.0, sector_deg=sector_deg)
    c, s = math.cos(math.radians(40.0)), math.sin(math.radians(40.0))
    far = np.array([[1.5 * c - 0.05, 1.5 * s - 0.05, 1.5 * c + 0.05, 1.5 * s + 0.05]])
    [d] = removal_decisions(far, scan, ORIGIN, params)
    assert d.action == PRUNE and d.index == 0


def test_occluded_far_is_kept() -> None:
    far = np.array([[1.5, -0.1, 1.7, 0.1]])
    assert removal_decisions(far, _scan(np.full(31, 0.8)), ORIGIN, PARAMS) == []


def test_returns_beyond_the_far_mean_free_space() -> None:
    far = np.array([[1.0, -0.1, 1.2, 0.1]])
    [d] = removal_decisions(far, _scan(np.full(31, 1.9)), ORIGIN, PARAMS)
    assert d.action == PRUNE


def test_far_no_beam_reaches_is_kept() -> None:
    far = np.array([[1.0, -0.001, 1.0005, 0.001]])
    sparse = _scan([np.inf, np.inf], aperture_deg=30.0)  # beams at ±15° only
    assert not slice_is_free(0.0, 0.0, 0.0, *far[0], sparse.angles_rad, sparse.ranges_m, 0, 1,
                             0.0, 0.05)


def test_a_return_exactly_at_the_slice_radius_plus_margin_is_in_the_slice() -> None:
    """Γ's bound is inclusive: a return exactly ``radius + margin`` away (as the kernel adds
    them) is the object still there; one a float farther is free space beyond it."""
    far = (1.0, -0.1, 1.2, 0.1)
    scan = _scan([np.inf] * 31)
    angles, half_step, margin = scan.angles_rad, abs(scan.angle_increment) / 2, 0.05
    _, _, radius = rect_slice(0.0, 0.0, 0.5 * (angles[0] + angles[30]), *far)
    ranges = np.full(31, np.inf)
    ranges[15] = radius + margin
    assert not slice_is_free(0.0, 0.0, 0.0, *far, angles, ranges, 0, 30, half_step, margin)
    ranges[15] = np.nextafter(radius + margin, np.inf)
    assert slice_is_free(0.0, 0.0, 0.0, *far, angles, ranges, 0, 30, half_step, margin)


def _slice_is_free_beam_by_beam(ox, oy, heading, rect, angles, ranges, k0, k1, half_step,
                                margin) -> bool:
    """slice_is_free without its jump to the beams that can reach Γ: every beam of the sector
    tried."""
    mid = 0.5 * (angles[k0] + angles[k1])
    lo, hi, radius = rect_slice(ox, oy, heading + mid, *rect)
    reached = False
    for k in range(k0, k1 + 1):
        if angles[k] + half_step < lo + mid or angles[k] - half_step > hi + mid:
            continue
        reached = True
        if ranges[k] <= radius + margin:
            return False
    return reached


@settings(max_examples=300, deadline=None)
@given(beams=st.integers(2, 40), spread=st.floats(0.05, 1.0), first=st.integers(0, 39),
       width=st.integers(0, 39), at=st.floats(-0.2, 1.2), distance=st.floats(0.2, 5.0),
       size=st.floats(0.001, 1.0), heading=st.floats(-math.pi, math.pi),
       ranges=st.lists(st.floats(0.0, 6.0) | st.just(math.inf), min_size=40, max_size=40),
       margin=st.floats(0.0, 0.3))
@example(beams=3, spread=1.5 * 3 / (2 * math.pi), first=0, width=2, at=4.425 / 4.5,
         distance=1.0, size=0.05 / 1.5, heading=0.0, ranges=[math.inf] * 40, margin=0.05)
@example(beams=40, spread=0.5, first=0, width=39, at=0.9, distance=1.0, size=0.01, heading=0.0,
         ranges=[math.inf] * 40, margin=0.05)
@example(beams=40, spread=0.5, first=10, width=20, at=0.9, distance=1.0, size=0.01,
         heading=0.0, ranges=[math.inf] * 40, margin=0.05)
@example(beams=5, spread=0.5, first=2, width=0, at=1.2, distance=1.0, size=0.01, heading=0.0,
         ranges=[math.inf] * 40, margin=0.05)
def test_the_beams_slice_is_free_tries_are_every_beam_that_can_reach_the_slice(
        beams: int, spread: float, first: int, width: int, at: float, distance: float,
        size: float, heading: float, ranges: list[float], margin: float) -> None:
    """The jump to the beams whose footprint can meet Γ leaves out none of them, in fine scans
    and in coarse ones. The first example: beams at −1.5, 0 and 1.5 rad, Γ at 2.15–2.2 rad,
    inside the last beam's footprint (to 2.25); `(lo − half_step − a0) * step` for `/ step`
    starts past it (and in a fine scan, the next two, the jump's end falls short). A slice
    anywhere from before the sector to past it; one-beam sectors too (where the jump must not be
    taken: no step to divide by; the last example), and the answer a bool."""
    increment = spread * 2 * math.pi / beams
    angles = -0.5 * increment * (beams - 1) + increment * np.arange(beams)
    k0 = min(first, beams - 1)
    k1 = min(k0 + width, beams - 1)
    a0, a1 = angles[k0], angles[k1]
    direction = heading + a0 + at * (a1 - a0 + increment) - 0.5 * increment
    centre = distance * np.array([math.cos(direction), math.sin(direction)])
    half = 0.5 * size * distance * increment
    rect = (*(centre - half), *(centre + half))
    returns = np.array(ranges[:beams])
    expected = _slice_is_free_beam_by_beam(0.0, 0.0, heading, rect, angles, returns, k0, k1,
                                           increment / 2, margin)
    assert slice_is_free(0.0, 0.0, heading, *rect, angles, returns, k0, k1, increment / 2,
                         margin) == expected


@pytest.mark.parametrize("edge", [0, 1])
def test_a_beam_exactly_on_the_slice_edge_reaches_it(edge: int) -> None:
    """Γ's angular bounds are inclusive: a beam (of no width here) exactly along Γ's lower or
    upper edge, as the kernel computes it, reaches Γ, and its return inside keeps the FAR."""
    far = (1.0, 0.05, 1.2, 0.2)
    angles = np.linspace(math.radians(-15.0), math.radians(15.0), 31)
    mid = 0.5 * (angles[0] + angles[30])
    along = rect_slice(0.0, 0.0, mid, *far)[edge] + mid
    # the beam next outside the edge, moved onto it (the beams stay in order)
    k = 15 + (math.floor, math.ceil)[edge](math.degrees(along))
    angles[k] = along
    ranges = np.full(31, np.inf)
    assert slice_is_free(0.0, 0.0, 0.0, *far, angles, ranges, 0, 30, 0.0, 0.05)
    ranges[k] = 1.1
    assert not slice_is_free(0.0, 0.0, 0.0, *far, angles, ranges, 0, 30, 0.0, 0.05)


def test_fig5a_one_radial_border_shrinks() -> None:
    # The FAR reaches above the upper radial border; the part inside A is free.
    far = np.array([[1.2, 0.1, 1.4, 0.6]])
    [d] = removal_decisions(far, _scan([np.inf] * 31), ORIGIN, PARAMS)
    assert d.action == SHRINK
    kx0, ky0, kx1, ky1 = d.keep
    assert (kx0, kx1) == (1.2, 1.4) and ky1 == 0.6 and ky0 > 0.1
    assert not rect_inside_triangle(_tri(), kx0, ky0 + 1e-9, kx1, ky1)
    assert math.isclose(ky0, 1.2 * math.tan(HALF), rel_tol=1e-9)


def test_fig5b_two_radial_borders_split() -> None:
    far = np.array([[1.0, -0.7, 1.1, 0.7]])
    [d] = removal_decisions(far, _scan([np.inf] * 31), ORIGIN, PARAMS)
    assert d.action == SPLIT
    low, high = sorted([d.keep, d.new], key=lambda r: r[1])
    assert low[1] == -0.7 and high[3] == 0.7
    assert math.isclose(low[3], -1.0 * math.tan(HALF), rel_tol=1e-9)
    assert math.isclose(high[1], 1.0 * math.tan(HALF), rel_tol=1e-9)


def test_fig5_object_inside_p0_keeps_the_far() -> None:
    far = np.array([[1.0, -0.7, 1.1, 0.7]])
    ranges = np.full(31, np.inf)
    ranges[15] = 1.05
    assert removal_decisions(far, _scan(ranges), ORIGIN, PARAMS) == []


def _quarter_radian_laser(reach: float) -> tuple[PerceptionParams, Scan, np.ndarray]:
    """Three free beams 0.25 rad apart about the x axis, one sector, min_cut 0.25: A's far edge
    is upright (cos −0.25 = cos 0.25), at x = reach·cos 0.25. Params, scan and A."""
    params = dataclasses.replace(PARAMS, perceptual_range=reach, min_cut=0.25, sector_deg=90.0)
    scan = Scan(0, np.full(3, np.inf), -0.25, 0.25, 0.0, 4.0, "laser")
    return params, scan, laser_triangle(0.0, 0.0, 0.0, -0.25, 0.25, reach)


def test_a_p0_exactly_min_cut_wide_is_cut_and_a_thinner_one_is_not() -> None:
    """``min_cut`` is the thinnest P0 analysed, inclusive. A FAR from A's far edge x_e less
    min_cut to past A has a P0 exactly min_cut wide (in binary: x_e lies in [2, 4), where 0.25
    is a whole number of ulps); a hair thinner, none."""
    params, scan, tri = _quarter_radian_laser(4.0)
    x_e = tri[1, 0]
    far = np.array([[x_e - 0.25, -0.1, x_e + 0.5, 0.1]])
    assert x_e - far[0, 0] == 0.25
    [d] = removal_decisions(far, scan, ORIGIN, params)
    assert d.action == SHRINK and d.keep == (x_e, -0.1, x_e + 0.5, 0.1)
    far[0, 0] = math.nextafter(far[0, 0], math.inf)
    assert removal_decisions(far, scan, ORIGIN, params) == []


def _reference_decisions(rects, scan: Scan, sensor: Pose2D, params: PerceptionParams):
    """Section V written again from the paper, with shapely and plain math, sector by sector:
    a FAR inside the sector's triangle A whose slice Γ is free is pruned; else its largest
    strip P0 inside A (full height cut in x, or full width cut in y; the larger area, then the
    longer cut) with a free Γ is cut away, keeping the remainders of at least ``min_cut``."""
    import shapely

    angles, ranges = scan.angles_rad, scan.ranges_m
    reach = min(scan.range_max, params.perceptual_range)
    half = abs(scan.angle_increment) / 2

    def direction(a: float) -> tuple[float, float]:
        return math.cos(sensor.theta + a), math.sin(sensor.theta + a)

    def gamma_free(box, k0: int, k1: int) -> bool:
        mid = (angles[k0] + angles[k1]) / 2
        corners = [(box[i], box[j]) for i, j in ((0, 1), (2, 1), (2, 3), (0, 3))]
        rel = [math.remainder(math.atan2(y - sensor.y, x - sensor.x) - sensor.theta - mid,
                              2 * math.pi) + mid for x, y in corners
               if (x, y) != (sensor.x, sensor.y)]
        radius = max(math.dist((x, y), (sensor.x, sensor.y)) for x, y in corners)
        inside = [k for k in range(k0, k1 + 1)
                  if angles[k] + half >= min(rel) and angles[k] - half <= max(rel)]
        return bool(inside) and all(ranges[k] > radius + params.removal_margin
                                    for k in inside)

    def strip(A, box, axis: int):
        x0, y0, x1, y1 = box
        spans = []
        for c in ((y0, y1) if axis == 0 else (x0, x1)):
            line = shapely.LineString([(-1e6, c), (1e6, c)] if axis == 0 else
                                      [(c, -1e6), (c, 1e6)])
            cut = A.intersection(line)
            if cut.is_empty:
                return None
            lo, hi = (cut.bounds[0], cut.bounds[2]) if axis == 0 else (cut.bounds[1],
                                                                          cut.bounds[3])
            spans.append((lo, hi))
        lo = max(spans[0][0], spans[1][0], x0 if axis == 0 else y0)
        hi = min(spans[0][1], spans[1][1], x1 if axis == 0 else y1)
        return None if lo > hi else (lo, hi)

    decisions = {}
    for k0, k1 in sector_beams(len(ranges), scan.angle_increment, params.sector_deg):
        ox, oy = sensor.x, sensor.y
        (ax, ay), (bx, by) = direction(angles[k0]), direction(angles[k1])
        A = shapely.Polygon([(ox, oy), (ox + reach * ax, oy + reach * ay),
                             (ox + reach * bx, oy + reach * by)])
        for j, box in enumerate(map(tuple, rects)):
            if j in decisions:
                continue
            if A.buffer(1e-9).covers(shapely.box(*box)):
                if gamma_free(box, k0, k1):
                    decisions[j] = (PRUNE, None, None)
                continue
            candidates = []
            for axis in (0, 1):
                span = strip(A, box, axis)
                if span is not None:
                    other = box[3] - box[1] if axis == 0 else box[2] - box[0]
                    candidates.append(((span[1] - span[0]) * other, span[1] - span[0], axis,
                                       span))
            if not candidates:
                continue
            _, cut, axis, (clo, chi) = max(candidates, key=lambda c: (c[0], c[1]))
            p0 = (clo, box[1], chi, box[3]) if axis == 0 else (box[0], clo, box[2], chi)
            if cut < params.min_cut or not gamma_free(p0, k0, k1):
                continue
            lo, hi = (box[0], box[2]) if axis == 0 else (box[1], box[3])
            if clo <= lo and chi >= hi:
                continue
            parts = [(a, b) for a, b in ((lo, clo), (chi, hi)) if b - a >= params.min_cut]
            if not parts:
                decisions[j] = (PRUNE, None, None)
                continue
            boxes = [(a, box[1], b, box[3]) if axis == 0 else (box[0], a, box[2], b)
                     for a, b in parts]
            decisions[j] = (SHRINK if len(boxes) == 1 else SPLIT, boxes[0],
                            boxes[1] if len(boxes) == 2 else None)
    return decisions


def test_decisions_equal_an_independent_reference() -> None:
    """The one-pass kernel (footprint pre-filter, sector windows, its own geometry) against
    ``_reference_decisions`` on random FARs and scans of a 360° laser."""
    rng = np.random.default_rng(4)
    compared = {PRUNE: 0, SHRINK: 0, SPLIT: 0}
    for _ in range(40):
        n = 360
        scan = Scan(0, np.where(rng.random(n) < 0.5, np.inf, rng.uniform(0.2, 4.0, n)),
                    -math.pi, 2 * math.pi / n, 0.0, 4.0, "laser")
        # among them FARs out of the laser's reach (which the kernel never sees: its decisions
        # must come back under the FARs' own rows)
        corner = rng.permutation(np.concatenate([rng.uniform(-4, 4, (60, 2)),
                                                 rng.uniform(-12, 12, (40, 2))]))
        rects = np.column_stack([corner, corner + rng.uniform(0, 0.6, (100, 2))])
        sensor = Pose2D(0.1, -0.2, float(rng.uniform(-3, 3)))
        got = {d.index: d for d in removal_decisions(rects, scan, sensor, PARAMS)}
        expected = _reference_decisions(rects, scan, sensor, PARAMS)
        assert sorted(got) == sorted(expected)
        for j, (action, keep, new) in expected.items():
            d = got[j]
            assert d.action == action
            for mine, theirs in ((d.keep, keep), (d.new, new)):
                assert (mine is None) == (theirs is None)
                if theirs is not None:
                    assert np.allclose(mine, theirs, rtol=0, atol=1e-9)
            compared[action] += 1
    assert min(compared.values()) >= 5, compared  # every kind of decision was exercised



def _unfiltered_decisions(rects, scan, sensor, params) -> list:
    """``_analyse`` without any of its pre-filters (reach, footprint, sector windows): every FAR
    tried in every sector in order, by the kernel's own per-sector analysis."""
    from pafart_tools.perception import KEEP, _analyse_far, _sector_array

    scan = scan.counter_clockwise()
    sectors = _sector_array(len(scan.ranges_m), scan.angle_increment, params.sector_deg)
    ranges = np.where(scan.ranges_m >= max(params.min_range, scan.range_min), scan.ranges_m, 0.0)
    max_range = min(scan.range_max, params.perceptual_range)
    angles, half = scan.angles_rad, abs(scan.angle_increment) / 2
    actions, out = np.zeros(len(rects), dtype=np.int64), np.zeros((len(rects), 2, 4))
    for j in range(len(rects)):
        for k0, k1 in sectors:
            tri = laser_triangle(sensor.x, sensor.y, sensor.theta, angles[k0], angles[k1],
                                 max_range)
            _analyse_far(j, rects, tri, sensor.x, sensor.y, sensor.theta, angles, ranges, k0, k1,
                         half, params.removal_margin, params.min_cut, actions, out)
            if actions[j] != KEEP:
                break
    return [(j, int(actions[j]), tuple(out[j].ravel())) for j in np.flatnonzero(actions)]


def _decisions(rects, scan, sensor, params) -> list:
    """``removal_decisions`` in ``_unfiltered_decisions``' form, to compare the two."""
    return [(d.index, d.action, tuple(np.concatenate([d.keep or (0.0,) * 4, d.new or (0.0,) * 4])))
            for d in removal_decisions(rects, scan, sensor, params)]


def _assert_decided_as_by_the_full_analysis(rects, scan, sensor, params=None) -> None:
    """``removal_decisions`` equals the full analysis bit for bit (default: a 4 m laser)."""
    params = params or dataclasses.replace(PARAMS, perceptual_range=4.0)
    assert _decisions(rects, scan, sensor, params) == _unfiltered_decisions(rects, scan, sensor,
                                                                            params)


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), beams=st.sampled_from([360, 181, 40, 7]),
       clockwise=st.booleans())
def test_prefilters_keep_exactly_what_the_full_analysis_keeps(seed: int, beams: int,
                                                              clockwise: bool) -> None:
    """The fast "keep" paths (``_footprint_passes``' nearest point in a beam's footprint, the
    reach and the sector windows) never keep a FAR the full analysis would change: decisions
    equal bit for bit, on scans cast against walls whose FARs hug them, lie a little in front
    of or behind them (thin, degenerate, narrower than a beam gap), or stand for objects gone."""
    from pafart_tools.geometry import cast_rays

    rng = np.random.default_rng(seed)
    walls = []
    for _ in range(rng.integers(1, 5)):
        x, y = rng.uniform(-4, 4, 2)
        walls.append((x, y, x + rng.uniform(0, 3) * rng.integers(0, 2),
                      y + rng.uniform(0, 3) * rng.integers(0, 2)))
    walls = np.array(walls)
    sensor = Pose2D(*rng.uniform(-3, 3, 2), float(rng.uniform(-math.pi, math.pi)))
    aperture = 2 * math.pi * (beams - 1) / beams if beams > 100 else rng.uniform(0.5, 4.0)
    angles = -aperture / 2 + aperture / (beams - 1) * np.arange(beams)
    ranges = cast_rays(np.array([[sensor.x, sensor.y]]), sensor.theta + angles[None, :],
                       walls, (-50.0, -50.0, 50.0, 50.0), 4.0)[0]
    ranges = ranges + rng.normal(0, rng.choice([0.0, 0.01, 0.03]), beams)
    gone = rng.uniform(-4, 4, (3, 2))  # objects no longer there: FARs the scan sees through
    fars = []
    for x0, y0, x1, y1 in np.concatenate([walls, np.column_stack([gone, gone + 0.3])]):
        for _ in range(4):
            t = np.sort(rng.uniform(0, 1, 2))
            bx0, bx1 = x0 + (x1 - x0) * t
            t = np.sort(rng.uniform(0, 1, 2))
            by0, by1 = y0 + (y1 - y0) * t
            shift = rng.normal(0, 0.04, 2) * rng.integers(0, 2)
            if rng.random() < 0.5:  # an object removed close in front of the wall
                toward = np.array([sensor.x - (bx0 + bx1) / 2, sensor.y - (by0 + by1) / 2])
                shift = toward / max(np.hypot(*toward), 1e-9) * rng.uniform(0.0, 0.15)
            grow = rng.uniform(0, 0.05, 2) * rng.integers(0, 2) + rng.uniform(0, 1e-3, 2) * (
                rng.random() < 0.2)
            fars.append((bx0 + shift[0], by0 + shift[1], bx1 + shift[0] + grow[0],
                         by1 + shift[1] + grow[1]))
    rects = np.array(fars)
    scan = Scan(0, ranges, float(angles[0]), float(angles[1] - angles[0]), 0.0, 4.0, "laser")
    if clockwise:
        scan = Scan(0, ranges[::-1].copy(), float(angles[-1]), float(angles[0] - angles[1]),
                    0.0, 4.0, "laser")
    got = _decisions(rects, scan, sensor, PARAMS)
    assert got == _unfiltered_decisions(rects, scan, sensor, PARAMS)


@settings(max_examples=200, deadline=None)
@given(beams=st.integers(2, 6), aperture_deg=st.floats(10.0, 180.0),
       sector_deg=st.sampled_from([30.0, 90.0, 180.0]), heading=st.floats(-math.pi, math.pi),
       where=st.lists(st.tuples(st.floats(-0.6, 0.6), st.floats(0.05, 0.95),
                                st.floats(0.001, 0.2)), min_size=1, max_size=6),
       occluded=st.lists(st.booleans(), min_size=6, max_size=6))
@example(beams=2, aperture_deg=172.0, sector_deg=180.0, heading=0.0, where=[(0.47, 0.2, 0.01)],
         occluded=[False] * 6)
def test_coarse_scans_and_wide_sectors_keep_exactly_what_the_full_analysis_keeps(
        beams: int, aperture_deg: float, sector_deg: float, heading: float,
        where: list[tuple[float, float, float]], occluded: list[bool]) -> None:
    """The pre-filters on the scans that stress their arithmetic: two to six beams up to 180°
    apart (a sector of two beams only, or beams wider than a sector), sectors up to the 180°
    allowed. Small FARs anywhere around the laser's aperture (``where``: the direction as a
    fraction of the aperture past its middle, the distance as a fraction of the range, the
    size), some beams blocked close in front; decisions equal the full analysis bit for bit.
    The example: a FAR seen only by the second of two beams 172° apart, past the sector's
    middle by nearly its whole half width."""
    aperture = math.radians(aperture_deg)
    step = aperture / (beams - 1)
    ranges = np.where(np.array(occluded[:beams]), 0.05, np.inf)
    scan = Scan(0, ranges, -aperture / 2, step, 0.0, 4.0, "laser")
    params = dataclasses.replace(PARAMS, sector_deg=sector_deg, perceptual_range=4.0)
    sensor = Pose2D(0.3, -0.2, heading)
    rects = []
    for direction, distance, size in where:
        angle, reach = heading + direction * aperture, 4.0 * distance
        cx, cy = sensor.x + reach * math.cos(angle), sensor.y + reach * math.sin(angle)
        rects.append((cx - size, cy - size, cx + size, cy + size))
    _assert_decided_as_by_the_full_analysis(np.array(rects), scan, sensor, params)


@settings(max_examples=200, deadline=None)
@given(turn=st.floats(-math.pi, math.pi) | st.sampled_from([0.0, math.pi / 2, math.pi,
                                                           -math.pi / 2]),
       offset=st.floats(-1.5, 1.5), beams=st.sampled_from([360, 181, 40, 7]),
       aperture_deg=st.sampled_from([360.0, 270.0, 180.0, 90.0]),
       beam=st.floats(0.0, 1.0), side=st.floats(0.8, 0.98), ccw=st.booleans(),
       distance=st.floats(0.5, 3.5))
@example(turn=0.0, offset=0.0, beams=7, aperture_deg=360.0, beam=0.5, side=0.95, ccw=True,
         distance=2.0)
@example(turn=0.0, offset=0.0, beams=7, aperture_deg=360.0, beam=0.5, side=0.95, ccw=False,
         distance=2.0)
@example(turn=math.pi, offset=0.0, beams=7, aperture_deg=360.0, beam=0.5, side=0.95, ccw=True,
         distance=2.0)
@example(turn=math.pi, offset=0.0, beams=7, aperture_deg=360.0, beam=0.5, side=0.95,
         ccw=False, distance=2.0)
@example(turn=math.pi / 2, offset=0.0, beams=7, aperture_deg=360.0, beam=0.5, side=0.95,
         ccw=True, distance=2.0)
@example(turn=math.pi / 2, offset=0.0, beams=7, aperture_deg=360.0, beam=0.5, side=0.95,
         ccw=False, distance=2.0)
@example(turn=math.pi / 2, offset=0.5, beams=360, aperture_deg=360.0, beam=0.0, side=0.875,
         ccw=False, distance=1.0)
@example(turn=math.pi / 2, offset=-0.5, beams=360, aperture_deg=360.0, beam=0.0, side=0.875,
         ccw=True, distance=1.0)
@example(turn=0.0, offset=-0.5, beams=360, aperture_deg=360.0, beam=0.0, side=0.875,
         ccw=True, distance=1.0)
@example(turn=0.0, offset=0.5, beams=360, aperture_deg=360.0, beam=0.0, side=0.875,
         ccw=False, distance=1.0)
def test_a_far_in_the_edge_of_one_beams_footprint_is_decided_as_by_the_full_analysis(
        turn: float, offset: float, beams: int, aperture_deg: float, beam: float, side: float,
        ccw: bool, distance: float) -> None:
    """A FAR much smaller than the beam spacing, inside one beam's footprint close to one of
    its edges, in a free scan: only that beam sees through it, so the footprint pre-filter must
    pass it on and it is changed as the full analysis changes it. The footprint's edges are
    the beam's direction turned by the heading ∓ half a spacing; an edge turned wrongly
    (``s / ws`` for ``s * ws``, ``c / wc`` for ``c * wc``) narrows the footprint past the FAR
    at some headings only, e.g. within half a spacing of 0 or π (``turn`` + ``offset`` half
    spacings), and most in coarse scans, where 1 − cos(half spacing) is large (``s / wc``
    likewise, near ±π/2); ``c / ws`` for ``c * ws`` narrows it in a fine scan just off ±π/2,
    where c is tiny, and ``s / ws`` just off 0 or π: the examples."""
    step = math.radians(aperture_deg) / (beams if aperture_deg == 360.0 else beams - 1)
    half_step = step / 2
    heading = math.remainder(turn + offset * half_step, 2 * math.pi)
    scan = Scan(0, np.full(beams, np.inf), -math.radians(aperture_deg) / 2, step, 0.0, 4.0,
                "laser")
    k = 1 + round(beam * (beams - 3))  # a beam with a neighbour either side, in a sector
    direction = heading + scan.angles_rad[k] + (side if ccw else -side) * half_step
    centre = distance * np.array([math.cos(direction), math.sin(direction)])
    size = distance * 0.01 * half_step  # a hundredth of the footprint's width across
    rects = np.array([[*(centre - size), *(centre + size)]])
    sensor = Pose2D(0.0, 0.0, heading)
    got = _decisions(rects, scan, sensor, PARAMS)
    expected = _unfiltered_decisions(rects, scan, sensor, PARAMS)
    assert expected, "the full analysis changes a FAR a free beam sees through"
    assert got == expected


@settings(max_examples=150, deadline=None)
@given(beams=st.sampled_from([3, 4, 5, 7, 12, 36, 360]), full=st.booleans(),
       aperture=st.floats(0.3, 6.2), heading=st.floats(-math.pi, math.pi),
       beam=st.floats(0.0, 1.0), edge=st.floats(-0.6, 0.6), distance=st.floats(0.2, 3.9),
       size=st.floats(1e-4, 0.3), seed=st.integers(0, 2**16),
       start=st.floats(-math.pi, math.pi) | st.just(None))
def test_a_far_in_any_beams_footprint_is_decided_as_by_the_full_analysis(
        beams: int, full: bool, aperture: float, heading: float, beam: float, edge: float,
        distance: float, size: float, seed: int, start: float | None) -> None:
    """One FAR in the footprint of any beam, the first and the last included, anywhere across
    it and a little past its edges (``edge``, in beam spacings), on full circles and partial
    apertures, symmetric about the heading or starting anywhere (``start``: many 360° lidars
    send 0..2π, a laser may look sideways), with about half the beams returning short of the
    range: the footprint window (its beam step, its wrap on a full circle) never keeps what
    the full analysis changes. Run at 3,000 examples against the window's step mutants
    (reports/mutation/answers.csv)."""
    rng = np.random.default_rng(seed)
    step = 2 * math.pi / beams if full else aperture / (beams - 1)
    angle_min = start if start is not None else -math.pi if full else -aperture / 2
    ranges = np.where(rng.random(beams) < 0.5, rng.uniform(0.05, 4.0, beams), np.inf)
    scan = Scan(0, ranges, angle_min, step, 0.0, 4.0, "laser")
    direction = heading + angle_min + (round(beam * (beams - 1)) + edge) * step
    centre = distance * np.array([math.cos(direction), math.sin(direction)])
    rects = np.array([[*(centre - size), *(centre + size)]])
    _assert_decided_as_by_the_full_analysis(rects, scan, Pose2D(0.0, 0.0, heading))


@settings(max_examples=100, deadline=None)
@given(beams=st.sampled_from([8, 36, 360]), centre=st.floats(0.5, 1.0),
       half_width=st.floats(0.5, 3.0), distance=st.floats(0.3, 3.0),
       heading=st.floats(-math.pi, math.pi), first_free=st.booleans())
@example(beams=360, centre=0.625, half_width=2.0, distance=2.0, heading=0.0, first_free=False)
def test_a_far_across_the_seam_of_a_full_circle_is_decided_as_by_the_full_analysis(
        beams: int, centre: float, half_width: float, distance: float, heading: float,
        first_free: bool) -> None:
    """On a full circle the last beam and the first are neighbours: a FAR centred in the gap
    between them, nearer the first (``centre`` of the gap past the last beam), wide enough to
    reach back into the last beam's footprint (``half_width`` in beam spacings), with only
    the last beam free (or the first too). The footprint window must wrap round the seam to
    find the last beam; one that does not (``full`` false) keeps the FAR."""
    step = 2 * math.pi / beams
    ranges = np.full(beams, 0.1)
    ranges[-1] = np.inf
    if first_free:
        ranges[0] = np.inf
    scan = Scan(0, ranges, -math.pi, step, 0.0, 4.0, "laser")
    direction = heading - math.pi + (beams - 1 + centre) * step
    middle = distance * np.array([math.cos(direction), math.sin(direction)])
    size = distance * math.tan(half_width * step / 2)
    rects = np.array([[*(middle - size), *(middle + size)]])
    _assert_decided_as_by_the_full_analysis(rects, scan, Pose2D(0.0, 0.0, heading))


@settings(max_examples=100, deadline=None)
@given(beams=st.sampled_from([7, 36, 181, 330]), spacing_deg=st.floats(0.25, 1.0),
       centre=st.floats(-1.0, -0.05), half_width=st.floats(0.3, 2.0),
       distance=st.floats(0.3, 3.0), heading=st.floats(-math.pi, math.pi),
       others_free=st.booleans())
@example(beams=330, spacing_deg=1.0, centre=-0.3, half_width=1.5, distance=2.0, heading=0.0,
         others_free=True)
@example(beams=7, spacing_deg=1.0, centre=-0.3, half_width=0.6, distance=2.0, heading=0.0,
         others_free=False)
def test_a_far_across_the_first_edge_of_a_partial_aperture_is_decided_as_by_the_full_analysis(
        beams: int, spacing_deg: float, centre: float, half_width: float, distance: float,
        heading: float, others_free: bool) -> None:
    """A FAR centred just before a partial scan's first beam (``centre`` beam spacings), wide
    enough to reach over it, the first beam free: the part inside the first sector is seen.
    A partial aperture has no seam; a window that wraps round one (a scan taken for a full
    circle: any aperture over 2/π rad, or within a radian of 2π, in the two mutants this
    kills) looks for that beam at the far end of the scan and keeps the FAR."""
    step = math.radians(spacing_deg) * (7.0 if beams == 7 else 1.0)
    ranges = np.full(beams, np.inf if others_free else 0.1)
    ranges[0] = np.inf
    scan = Scan(0, ranges, -step * (beams - 1) / 2, step, 0.0, 4.0, "laser")
    direction = heading + scan.angle_min + centre * step
    middle = distance * np.array([math.cos(direction), math.sin(direction)])
    size = distance * math.tan(half_width * step)
    rects = np.array([[*(middle - size), *(middle + size)]])
    _assert_decided_as_by_the_full_analysis(rects, scan, Pose2D(0.0, 0.0, heading))


@settings(max_examples=150, deadline=None)
@given(beams=st.sampled_from([12, 36, 180, 357]), gap=st.floats(1.05, 6.0),
       where=st.floats(0.0, 1.0), half_width=st.floats(0.3, 4.0), distance=st.floats(0.3, 3.0),
       heading=st.floats(-math.pi, math.pi), free=st.sampled_from(["first", "last", "both"]))
@example(beams=12, gap=1.25, where=0.25, half_width=1.0, distance=1.0, heading=1.125,
         free="first")
@example(beams=12, gap=1.25, where=0.75, half_width=1.0, distance=1.0, heading=-1.125,
         free="last")
def test_a_far_across_the_gap_behind_a_partial_aperture_is_decided_as_by_the_full_analysis(
        beams: int, gap: float, where: float, half_width: float, distance: float,
        heading: float, free: str) -> None:
    """A scan that is not a full circle leaves a gap (``gap`` beam spacings) between its last
    beam and its first. A FAR centred in the gap (``where`` across it), wide enough to reach
    into the last or the first beam's footprint, only those beams free: the footprint
    window must look at the beams on both sides of the gap. The first example, a 12-beam
    laser with a gap of 1.25 spacings, was kept by a window that looked at one side only;
    the second is its mirror (the FAR nearer the first beam, only the last one free)."""
    step = 2 * math.pi / (beams - 1 + gap)
    ranges = np.full(beams, 0.1)
    if free in ("first", "both"):
        ranges[0] = np.inf
    if free in ("last", "both"):
        ranges[-1] = np.inf
    scan = Scan(0, ranges, -step * (beams - 1) / 2, step, 0.0, 4.0, "laser")
    direction = heading + scan.angle_min + (beams - 1 + where * gap) * step
    middle = distance * np.array([math.cos(direction), math.sin(direction)])
    size = distance * math.tan(half_width * step)
    rects = np.array([[*(middle - size), *(middle + size)]])
    _assert_decided_as_by_the_full_analysis(rects, scan, Pose2D(0.0, 0.0, heading))


@pytest.mark.parametrize("side", ["low", "high"])
def test_a_remainder_exactly_min_cut_wide_is_kept(side: str) -> None:
    """A remainder of P0's cut is kept when at least ``min_cut`` wide, inclusive. The FAR's
    side is placed exactly min_cut past P0's end as the kernel computes it (P0's ends do not
    depend on the FAR's extent along the cut): beyond the far edge of A (high), or before
    A's apex narrows below the FAR's height (low); a hair less, and the FAR is pruned."""
    params, scan, tri = _quarter_radian_laser(3.5)  # A's far edge at x = 3.39
    far = [0.1, -0.1, 1.0, 0.1] if side == "low" else [2.0, -0.1, 5.0, 0.1]
    clo, _, chi, _, axis = largest_inner_subrect(tri, *far)
    assert axis == 0
    if side == "low":
        far[0] = clo - 0.25
        assert clo - far[0] == 0.25
    else:
        far[2] = chi + 0.25
        assert far[2] - chi == 0.25
    [d] = removal_decisions(np.array([far]), scan, ORIGIN, params)
    kept = (far[0], -0.1, clo, 0.1) if side == "low" else (chi, -0.1, far[2], 0.1)
    assert d.action == SHRINK and d.keep == kept
    if side == "low":
        far[0] = math.nextafter(far[0], math.inf)
    else:
        far[2] = math.nextafter(far[2], -math.inf)
    [d] = removal_decisions(np.array([far]), scan, ORIGIN, params)
    assert d.action == PRUNE


def test_a_far_across_the_gap_of_a_coarse_partial_aperture_is_cut_by_the_far_side() -> None:
    """Four beams 1.5 rad apart from 1.5 rad (the last at 6 rad, just short of a turn): a tall
    FAR in front of the sensor spans the gap from beam 0's side and reaches past the last beam,
    which alone is free. The footprint window on the gap's far side must hold the last beam: the
    full analysis cuts the FAR back to the aperture's edge (a window started at
    ``(other − width − half_step) · step``, not ``/ step``, missed it and kept the FAR)."""
    ranges = np.array([0.0, 0.0, 0.0, np.inf])
    scan = Scan(0, ranges, 1.5, 1.5, 0.0, 4.0, "laser")
    rects = np.array([[0.5, -0.2, 0.6, 1.2]])
    params = dataclasses.replace(PARAMS, perceptual_range=4.0)
    [d] = removal_decisions(rects, scan, ORIGIN, params)
    assert d.action == SHRINK and d.keep[0] == 0.5 and d.keep[2:] == (0.6, 1.2)
    assert math.isclose(d.keep[1], 0.6 * math.tan(6.0 - 2 * math.pi), rel_tol=1e-9)
    _assert_decided_as_by_the_full_analysis(rects, scan, ORIGIN, params)


@pytest.mark.parametrize("along_x", [True, False])
@pytest.mark.parametrize("shift", [0.0, 0.9, -1.3])
def test_a_long_far_whose_middle_is_out_of_range_and_one_end_in_it_is_decided(
        along_x: bool, shift: float) -> None:
    """A long thin FAR whose middle lies beyond the laser's range and whose near end lies
    within it: the reach pre-filter bounds its nearest point by the centre's distance less
    half its diagonal, and must not skip it. Lying across an axis of the world (``shift``
    places it there or not), a diagonal taken from x1 + x0 for x1 − x0 would be short. With
    it, a FAR out of reach listed first, and a point FAR exactly at the range (a bound equal
    to the range is not past it)."""
    length, thin = 4.0, 0.01
    lo, hi = shift - length / 2, shift + length / 2
    sensor_along, sensor_across = shift + 1.9, -3.6  # the near end 3.6 m off, the middle 4.1 m
    if along_x:
        rects = np.array([[lo, 0.0, hi, thin]])
        sensor = Pose2D(sensor_along, sensor_across, math.pi / 2)
    else:
        rects = np.array([[0.0, lo, thin, hi]])
        sensor = Pose2D(sensor_across, sensor_along, 0.0)
    out_of_reach = [100.0, 100.0, 100.5, 100.5]  # listed first, left out, the rest analysed
    on_the_limit = [sensor.x + 4.0 * math.cos(sensor.theta), sensor.y +
                    4.0 * math.sin(sensor.theta)] * 2  # a point exactly at the range
    rects = np.array([out_of_reach, *rects, on_the_limit])
    scan = Scan(0, np.full(360, np.inf), -math.pi, 2 * math.pi / 360, 0.0, 4.0, "laser")
    got = _decisions(rects, scan, sensor, PARAMS)
    expected = _unfiltered_decisions(rects, scan, sensor, PARAMS)
    assert [j for j, *_ in expected] == [1, 2], "the free beams reaching them change both"
    assert got == expected


# ---- points and the learner -----------------------------------------------------------------


def test_scan_points_drop_no_return_short_and_isolated() -> None:
    ranges = np.full(31, np.inf)
    ranges[5:10] = 1.0
    ranges[20] = 1.5  # isolated: no neighbour
    ranges[25:28] = 0.05
    params = PerceptionParams(min_range=0.1)
    pts = scan_points(_scan(ranges), ORIGIN, params)
    assert len(pts) == 5
    assert np.allclose(np.hypot(pts[:, 0], pts[:, 1]), 1.0)
    assert len(scan_points(_scan(ranges), ORIGIN, PerceptionParams(filter_isolated=False,
                                                                    min_range=0.1))) == 6


def _step(ranges, pose=ORIGIN, stamp=0) -> tuple[Step, Pose2D]:
    return Step(stamp, _scan(ranges)._replace(stamp_ns=stamp), None, pose, pose), pose


def test_learner_prunes_a_removed_object_and_fartna_keeps_it() -> None:
    wall = np.full(31, 1.5)
    for model in ("pafartna", "fartna"):
        learner = create_model(model, (-3, -3, 3, 3))
        learner.update(*_step(wall))
        assert learner.n_categories >= 1
        events = learner.update(*_step(np.full(31, np.inf), stamp=1))
        if model == "pafartna":
            assert learner.n_categories == 0
            assert {e.kind for e in events} == {"pruned"}
        else:
            assert learner.n_categories >= 1 and events == []


@pytest.mark.parametrize(("model", "name", "value"), [
    ("pafartna", "rho", "0.97"), ("fartna", "max_far_size", "0.4"), ("pafartna", "use_ir", "false"),
    ("grid", "grid_resolution", "0.1"), ("grid", "use_ir", "false")])
def test_every_model_parameter_can_be_set(model: str, name: str, value: str) -> None:
    learner = create_model(model, (-3, -3, 3, 3), {name: value})
    assert str(getattr(learner.params, name)).lower() == value


@pytest.mark.parametrize(("model", "name", "first"), [
    ("pafartna", "colour", "max_far_size, rho"), ("pafartna", "grid_resolution", "max_far_size"),
    ("grid", "max_far_size", "margin, use_ir, grid_resolution")])
def test_unknown_setting_lists_the_models_own(model: str, name: str, first: str) -> None:
    from pafart_tools import ConfigError

    with pytest.raises(ConfigError, match=f"not a parameter of model {model}; its parameters: "
                                          f"{first}"):
        create_model(model, (-3, -3, 3, 3), {name: "1"})


def test_sectors_of_the_smallest_and_degenerate_scans() -> None:
    """Two beams make one sector (a 2-beam laser still perceives removals); one beam, or beams
    all at one angle (no aperture), none; any increment, however wide, is split the same way."""
    assert sector_beams(2, 0.01, 10.0) == [(0, 1)]
    assert sector_beams(1, 0.01, 10.0) == []
    assert sector_beams(5, 0.0, 10.0) == []
    assert sector_beams(3, 1.0, 90.0) == [(0, 1), (1, 2)]
    assert sector_beams(3, -1.0, 90.0) == [(0, 1), (1, 2)]
    # an increment wider than a sector: each pair of beams one sector, none of a single beam
    assert sector_beams(3, 1.0, 30.0) == [(0, 1), (1, 2)]



@pytest.mark.parametrize("beams, increment", [(1, 0.01), (5, 0.0)])
def test_a_scan_without_sectors_changes_no_far(beams: int, increment: float) -> None:
    """One beam, or beams all at one angle, make no sector: a FAR in front of them, every beam
    free past it, is kept (the kernel is not asked: its footprint test divides by the
    aperture)."""
    scan = Scan(0, np.full(beams, np.inf), 0.0, increment, 0.0, 4.0, "laser")
    assert removal_decisions(np.array([[1.0, -0.1, 1.2, 0.1]]), scan, ORIGIN, PARAMS) == []


def test_returns_closer_than_min_range_occlude_and_one_at_it_is_free() -> None:
    """``min_range`` is the nearest reliable return, inclusive: beams that return exactly at it
    free a FAR nearer than it, beams that return closer (unreliable: no free space) keep it."""
    params = dataclasses.replace(PARAMS, min_range=0.5)
    far = np.array([[0.3, -0.05, 0.4, 0.05]])  # farthest corner 0.403 m, plus 0.05 margin
    [d] = removal_decisions(far, _scan([0.5] * 31), ORIGIN, params)
    assert d.action == PRUNE
    assert removal_decisions(far, _scan([0.01] * 31), ORIGIN, params) == []


@given(st.integers(2, 400), st.floats(1e-6, 1.0), st.floats(0.0, 300.0))
def test_a_beam_spacing_of_a_sector_or_more_makes_each_beam_pair_one_sector(
        n_beams: int, increment: float, narrower: float) -> None:
    """Sectors no wider than the beam spacing, down to the smallest ``sector_deg`` an option
    takes (1e-300°, which once asked numpy for 10^300 edges), leave each pair of neighbouring
    beams one sector."""
    deg = math.degrees(increment) / 10.0**narrower
    assert sector_beams(n_beams, increment, deg) == [(k, k + 1) for k in range(n_beams - 1)]


@given(st.integers(1, 12), st.integers(1, 60), st.floats(1.0, 90.0))
def test_an_aperture_of_k_sectors_makes_k_sectors(k: int, per_sector: int, deg: float) -> None:
    """A scan spanning k sectors exactly (up to the rounding of its increment) is cut into k
    ranges, not k + 1 with a sliver; one beam more makes it k + 1."""
    increment = math.radians(deg) / per_sector
    n_beams = k * per_sector + 1
    assert len(sector_beams(n_beams, increment, deg)) == k
    assert len(sector_beams(n_beams + 1, increment, deg)) == k + 1


def test_a_neighbour_exactly_filter_distance_away_is_on_the_same_surface() -> None:
    """The isolated-return filter's bound is inclusive: two returns exactly
    ``filter_distance`` apart (the distance as the filter computes it) both stay."""
    scan = Scan(0, np.array([1.0, 1.5, np.inf, np.inf]), 0.0, 0.01, 0.0, 4.0, "laser")
    plain = PerceptionParams(filter_isolated=False, filter_median=False)
    a, b = scan_points(scan, ORIGIN, plain)
    apart = float(np.hypot(b[0] - a[0], b[1] - a[1]))
    at = dataclasses.replace(plain, filter_isolated=True, filter_distance=apart)
    assert len(scan_points(scan, ORIGIN, at)) == 2
    closer = dataclasses.replace(at, filter_distance=np.nextafter(apart, 0.0))
    assert len(scan_points(scan, ORIGIN, closer)) == 0


def test_perception_parameters_cannot_change_under_a_learner() -> None:
    """A learner reads its PerceptionParams at every scan: they are frozen (and hashable), so
    no caller can change a running model's perception by assigning to the object it built."""
    learner = create_model("pafartna", (-3, -3, 3, 3))
    params = learner._perception
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.removal_margin = 1.0
    assert hash(params) == hash(PerceptionParams(**dataclasses.asdict(params)))


@settings(max_examples=200, deadline=None)
@given(_coord, _coord, st.floats(-10, 10), _coord, _coord, st.floats(-10, 10))
def test_sensor_pose_is_the_mount_rotated_by_the_robot(x, y, theta, mx, my, mtheta) -> None:
    got = sensor_pose(Pose2D(x, y, theta), Pose2D(mx, my, mtheta))
    rotation = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    expected = np.array([x, y]) + rotation @ np.array([mx, my])
    assert np.allclose([got.x, got.y], expected, rtol=0, atol=1e-12)
    assert got.theta == theta + mtheta


def _reference_points(scan: Scan, sensor: Pose2D, params: PerceptionParams) -> np.ndarray:
    """scan_points from its definition, one beam at a time: on a dense scan (more than two
    beams, at most 2° apart) a beam whose two neighbours lie on its surface (all three within
    filter_distance) takes their median; returns outside [min_range, range_max] go; then a
    return with no valid neighbour on its surface (nearer than filter_distance, or than the
    spacing of beams meeting a surface at 10° incidence) is dropped as isolated."""
    scan = scan.counter_clockwise()
    r, n, inc = list(scan.ranges_m), len(scan.ranges_m), scan.angle_increment
    dense = n > 2 and abs(inc) <= math.radians(2.0)
    filtered = list(r)
    if params.filter_median and dense:
        for k in range(1, n - 1):
            three = r[k - 1 : k + 2]
            if all(math.isfinite(v) for v in three) and max(three) - min(three) <= \
                    params.filter_distance:
                filtered[k] = sorted(three)[1]
    low = max(params.min_range, scan.range_min)
    valid = [math.isfinite(v) and low <= v <= scan.range_max for v in filtered]
    points = [(sensor.x + v * math.cos(sensor.theta + scan.angle_min + inc * k),
               sensor.y + v * math.sin(sensor.theta + scan.angle_min + inc * k))
              for k, v in enumerate(filtered)]
    grazing = 1.0 / math.sin(math.radians(10.0))
    keep = []
    for k in range(n):
        if not valid[k]:
            continue
        isolated = params.filter_isolated and dense and not any(
            0 <= j < n and valid[j] and math.dist(points[j], points[k]) <= max(
                params.filter_distance, grazing * filtered[k] * abs(inc),
                grazing * filtered[j] * abs(inc))
            for j in (k - 1, k + 1))
        if not isolated:
            keep.append(points[k])
    return np.array(keep).reshape(-1, 2)


@settings(max_examples=150, deadline=None)
@given(st.integers(1, 40), st.sampled_from([0.5, 1.0, 2.0, 2.5, 5.0]), st.booleans(),
       st.booleans(), st.floats(0.0, 0.5), st.integers(0, 2**32 - 1), st.booleans())
def test_scan_points_equal_their_definition(n, spacing_deg, median, isolated, min_range,
                                            seed, clockwise) -> None:
    rng = np.random.default_rng(seed)
    ranges = 1.0 + np.cumsum(rng.normal(0.0, 0.03, n))  # a surface, with jumps and gaps
    ranges[rng.random(n) < 0.15] += rng.uniform(0.2, 1.0)
    ranges[rng.random(n) < 0.1] = np.inf
    inc = math.radians(spacing_deg) * (-1 if clockwise else 1)
    scan = Scan(0, ranges, 0.3, inc, 0.0, 1.5, "laser")
    params = PerceptionParams(filter_median=median, filter_isolated=isolated, min_range=min_range)
    sensor = Pose2D(0.2, -0.1, 0.7)
    got, expected = scan_points(scan, sensor, params), _reference_points(scan, sensor, params)
    assert got.shape == expected.shape
    assert np.allclose(got, expected, rtol=0, atol=1e-12)


def test_points_on_the_edge_of_fart_space_are_kept_and_outside_counted() -> None:
    from pafart_tools.perception import _to_unit

    points = np.array([[0.0, 0.0], [2.0, 2.0], [1.0, 0.5], [-1e-9, 0.5], [0.5, 2.0 + 1e-9],
                       [0.5, 0.5], [2.0 + 1e-9, 0.5], [0.5, -1e-9]])  # out past each side
    inside, dropped = _to_unit(points, 0.0, 0.0, 0.5)
    assert np.array_equal(inside, [[0.0, 0.0], [1.0, 1.0], [0.5, 0.25], [0.25, 0.25]])
    assert dropped == 4


def test_a_scan_of_two_beams_is_too_sparse_to_filter() -> None:
    """Filtering needs more than two beams: with two, both returns stay though they are far
    apart; with a third beside the first, the far one goes as isolated."""
    two = Scan(0, np.array([1.0, 1.4]), 0.0, math.radians(1.0), 0.0, 4.0, "laser")
    assert len(scan_points(two, ORIGIN, PARAMS)) == 2
    three = Scan(0, np.array([1.0, 1.0, 1.4]), 0.0, math.radians(1.0), 0.0, 4.0, "laser")
    assert len(scan_points(three, ORIGIN, PARAMS)) == 2


@pytest.mark.parametrize(("incidence_deg", "kept"), [(10.5, 2), (9.5, 0)])
def test_neighbours_count_as_one_surface_down_to_10_degrees_incidence(incidence_deg: float,
                                                                      kept: int) -> None:
    """Two returns 2° apart lie on one surface when they are closer than the spacing of beams
    meeting a surface at 10° incidence (r·Δθ/sin 10°, the farther return's r): placed where a
    10.5° rule would still join them they are kept; where only a 9.5° rule would, both go."""
    inc, near = math.radians(2.0), 1.5

    def spacing_at(incidence: float, far: float) -> float:
        return far * inc / math.sin(math.radians(incidence))

    def apart(far: float) -> float:
        return math.hypot(far * math.cos(inc) - near, far * math.sin(inc))

    lo, hi = near, 5.0  # the far range at which the two returns are spacing_at(incidence) apart
    for _ in range(100):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if apart(mid) < spacing_at(incidence_deg, mid) else (lo, mid)
    scan = Scan(0, np.array([near, lo, np.inf]), 0.0, inc, 0.0, 8.0, "laser")
    params = PerceptionParams(filter_median=False)
    assert len(scan_points(scan, ORIGIN, params)) == kept


def test_returns_exactly_at_min_range_and_at_max_range_are_points() -> None:
    """Valid is [min_range, max_range], both ends closed (mutmut: `<` at either end survived).
    Beams 1° apart on one wall-like arc, so no filter takes them."""
    params = PerceptionParams(min_range=0.5, perceptual_range=10.0)
    ranges = np.array([0.5, 0.5, 0.5, 2.0, 2.0, 2.0])
    scan = Scan(0, ranges, 0.0, math.radians(1.0), 0.0, 2.0, "laser")
    points = scan_points(scan, ORIGIN, params)
    assert np.allclose(np.hypot(points[:, 0], points[:, 1]), ranges)


def test_a_spike_exactly_filter_distance_high_is_smoothed() -> None:
    """The median of three applies when the three lie within filter_distance, the bound
    included: 1.0, 1.25, 1.0 with filter_distance 0.25 (exact in binary) gives 1.0."""
    params = PerceptionParams(filter_distance=0.25, filter_isolated=False, perceptual_range=10.0)
    scan = Scan(0, np.array([1.0, 1.0, 1.25, 1.0, 1.0]), 0.0, math.radians(1.0), 0.0, 4.0,
                "laser")
    points = scan_points(scan, ORIGIN, params)
    assert np.allclose(np.hypot(points[:, 0], points[:, 1]), 1.0)


def test_the_scan_kernel_is_the_python_it_is_written_in() -> None:
    """numba reads no array past its end: the kernel's own Python (which would) gives the same
    points on scans of every length, with the filters on."""
    from pafart_tools.perception import _scan_points

    rng = np.random.default_rng(5)
    for n in (3, 4, 5, 17, 90):
        r = np.where(rng.random(n) < 0.2, np.inf, rng.uniform(0.3, 3.0, n))
        args = (r, -0.3, math.radians(1.0), 0.1, -0.2, 0.4, 0.2, 3.5, True, True, 0.1)
        assert np.array_equal(_scan_points(*args), _scan_points.py_func(*args))


def test_a_point_far_seen_past_by_a_hair_more_than_the_margin_is_pruned() -> None:
    """A FAR of one point (a category that learned one point) and the beam through it
    returning 1e-10 m past it plus the margin: free, so pruned, by the fast path as by the
    full analysis (the fast test's tolerance only ever widens what it lets through)."""
    rects = np.array([[2.0, 0.0, 2.0, 0.0]])
    scan = Scan(0, np.array([0.5, 2.0 + PARAMS.removal_margin + 1e-10, 0.5]), -0.01, 0.01, 0.0,
                4.0, "laser")
    sensor = Pose2D(0.0, 0.0, 0.0)
    assert [(d.index, d.action) for d in removal_decisions(rects, scan, sensor, PARAMS)] == \
        [(0, PRUNE)]
    _assert_decided_as_by_the_full_analysis(rects, scan, sensor)


def test_a_far_behind_a_coarse_scan_seen_past_by_its_last_beam_only_is_cut() -> None:
    """Five beams 1.5 rad apart: a 6 rad aperture, whose footprints (7.5 rad) the footprint
    test reads as a full circle. A FAR behind the sensor, its centre past the first beam's
    side of the gap between the last beam and the first: only the last beam sees past it,
    and the FAR's part in the last sector is cut off as by the full analysis."""
    rects = np.array([[-1.0, -0.8, -0.6, 0.5]])
    scan = Scan(0, np.array([0.1, 0.1, 0.1, 0.1, np.inf]), -3.0, 1.5, 0.0, 4.0, "laser")
    sensor = Pose2D(0.0, 0.0, 0.0)
    params = dataclasses.replace(PARAMS, perceptual_range=4.0)
    assert [d.action for d in removal_decisions(rects, scan, sensor, params)] in (
        [SHRINK], [SPLIT], [PRUNE])
    _assert_decided_as_by_the_full_analysis(rects, scan, sensor, params)


def test_a_far_the_sensor_stands_in_seen_past_within_a_metre_is_cut_as_by_the_full_analysis(
        ) -> None:
    """A thin FAR along a wall the robot now stands in (its nearest point is the sensor, 0 m
    away) and every beam returning 0.9 m off, past the FAR's part in the sector along it
    (the heading turned 15° so that the FAR lies along the middle of a sector): the fast path
    lets it through and it is cut, as by the full analysis."""
    rects = np.array([[-0.3, -0.01, 0.8, 0.01]])
    scan = Scan(0, np.full(360, 0.9), -math.pi, 2 * math.pi / 360, 0.0, 4.0, "laser")
    sensor = Pose2D(0.0, 0.0, math.radians(15.0))
    assert [d.action for d in removal_decisions(rects, scan, sensor, PARAMS)] != []
    _assert_decided_as_by_the_full_analysis(rects, scan, sensor)
