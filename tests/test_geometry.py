"""Ray casting and disc clearance against independent brute force."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from pafart_tools.geometry import cast_rays, disc_clearance, ray_box_distance


def brute_force_range(ox, oy, angle, boxes, bounds, max_range) -> float:
    """Nearest crossing of the beam segment with any box edge or boundary edge (or inf)."""
    dx, dy = math.cos(angle) * max_range, math.sin(angle) * max_range
    edges = []
    for x0, y0, x1, y1 in [*boxes, bounds]:
        edges += [((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)),
                  ((x0, y1), (x0, y0))]
    for x0, y0, x1, y1 in boxes:
        if x0 <= ox <= x1 and y0 <= oy <= y1:
            return 0.0
    best = math.inf
    for (ax, ay), (bx, by) in edges:
        ex, ey = bx - ax, by - ay
        denom = dx * ey - dy * ex
        if denom == 0:
            continue
        t = ((ax - ox) * ey - (ay - oy) * ex) / denom
        u = ((ax - ox) * dy - (ay - oy) * dx) / denom
        if 0 <= t <= 1 and 0 <= u <= 1:
            best = min(best, t * max_range)
    return best


_coord = st.floats(0.05, 4.95)


def _grazes_a_corner(origin, angle, rects) -> bool:
    dx, dy = math.cos(angle), math.sin(angle)
    for x0, y0, x1, y1 in rects:
        for cx, cy in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)):
            along = (cx - origin[0]) * dx + (cy - origin[1]) * dy
            if along >= 0 and abs((cx - origin[0]) * dy - (cy - origin[1]) * dx) < 1e-9:
                return True
    return False


@settings(max_examples=200, deadline=None)
@given(
    origin=st.tuples(_coord, _coord),
    angles=st.lists(st.floats(-math.pi, math.pi), min_size=1, max_size=12),
    boxes=st.lists(st.tuples(_coord, _coord, st.floats(0.01, 1.5), st.floats(0.01, 1.5)),
                   max_size=5),
)
def test_cast_rays_equals_brute_force(origin, angles, boxes) -> None:
    rects = [(x, y, min(x + w, 5.0), min(y + h, 5.0)) for x, y, w, h in boxes]
    bounds = (0.0, 0.0, 5.0, 5.0)
    got = cast_rays(np.array(origin), np.array([angles]), np.array(rects).reshape(-1, 4),
                    bounds, 2.5)[0]
    for a, r in zip(angles, got, strict=True):
        if _grazes_a_corner(origin, a, rects):
            continue  # hit or miss is decided by the last bit there; both answers are right
        expected = brute_force_range(*origin, a, rects, bounds, 2.5)
        if math.isinf(expected):
            assert math.isinf(r)
        else:
            assert abs(r - expected) <= 1e-9


def test_axis_parallel_beams_and_grazing() -> None:
    boxes = np.array([[1.0, 1.0, 2.0, 2.0]])
    ranges = cast_rays(np.array([0.0, 1.0]), np.array([[0.0, math.pi / 2, -math.pi / 2]]),
                       boxes, (-1.0, -1.0, 3.0, 3.0), 5.0)[0]
    assert ranges.tolist() == [1.0, 2.0, 2.0]  # along the bottom edge, then the walls
    assert ray_box_distance(np.array([1.5, 1.5]), np.array([1.0, 0.0]), boxes) == 0.0


def test_disc_clearance_against_sampling() -> None:
    rng = np.random.default_rng(0)
    boxes = np.array([[2.0, 2.0, 3.0, 2.5], [0.5, 3.5, 1.0, 4.5]])
    bounds = (0.0, 0.0, 5.0, 5.0)
    for _ in range(200):
        p = rng.uniform(0.5, 4.5, 2)
        if any(np.hypot(max(b[0] - p[0], 0, p[0] - b[2]), max(b[1] - p[1], 0, p[1] - b[3])) < 0.3
               for b in boxes):
            continue
        heading = rng.uniform(-math.pi, math.pi)
        t = disc_clearance(p, heading, 0.25, boxes, bounds)
        d = np.array([math.cos(heading), math.sin(heading)])

        def touches(s: float, p=p, d=d) -> bool:
            c = p + s * d
            if not (0.25 <= c[0] <= 4.75 and 0.25 <= c[1] <= 4.75):
                return True
            return any(np.hypot(max(b[0] - c[0], 0, c[0] - b[2]),
                                max(b[1] - c[1], 0, c[1] - b[3])) < 0.25 - 1e-9 for b in boxes)

        assert not any(touches(s) for s in np.linspace(0, t - 1e-6, 60))
        assert touches(t + 1e-6)
