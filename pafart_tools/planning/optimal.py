"""The reference path of the navigation metrics: the shortest collision-free path of a disc robot
in the true world — a visibility graph over obstacles grown by the robot radius (square-grown,
so it is conservative at the corners), searched with Dijkstra."""

from __future__ import annotations

import heapq
import math

import numpy as np

__all__ = ["segment_is_free", "shortest_path", "shortest_path_length"]

_EPS = 1e-9


def _strictly_inside(x: float, y: float, box) -> bool:
    return box[0] + _EPS < x < box[2] - _EPS and box[1] + _EPS < y < box[3] - _EPS


def segment_is_free(a, b, boxes: np.ndarray, free_box) -> bool:
    """Whether the segment a→b stays in ``free_box`` and out of every box's interior
    (running along a box's edge or touching its corner is allowed)."""
    fx0, fy0, fx1, fy1 = free_box
    for x, y in (a, b):
        if not (fx0 - _EPS <= x <= fx1 + _EPS and fy0 - _EPS <= y <= fy1 + _EPS):
            return False
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    for box in boxes:
        t0, t1 = 0.0, 1.0
        for origin, d, lo, hi in ((ax, dx, box[0], box[2]), (ay, dy, box[1], box[3])):
            if d == 0.0:
                if not lo < origin < hi:
                    t0, t1 = 1.0, 0.0
                continue
            ta, tb = (lo - origin) / d, (hi - origin) / d
            t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
        if t1 - t0 > _EPS:
            tm = (t0 + t1) / 2
            if _strictly_inside(ax + tm * dx, ay + tm * dy, box):
                return False
    return True


def shortest_path(start, goal, obstacles, bounds, radius: float) -> tuple[float, list]:
    """(length, vertices) of the shortest path of a disc of ``radius``; (inf, []) if none."""
    r = float(radius)
    grown = np.asarray(obstacles, dtype=np.float64).reshape(-1, 4) + np.array([-r, -r, r, r])
    x0, y0, x1, y1 = (float(v) for v in bounds)
    free_box = (x0 + r, y0 + r, x1 - r, y1 - r)
    start, goal = tuple(map(float, start[:2])), tuple(map(float, goal[:2]))

    def free_point(p) -> bool:
        return (free_box[0] - _EPS <= p[0] <= free_box[2] + _EPS
                and free_box[1] - _EPS <= p[1] <= free_box[3] + _EPS
                and not any(_strictly_inside(p[0], p[1], g) for g in grown))

    if not (free_point(start) and free_point(goal)):
        return math.inf, []
    nodes = [start, goal]
    for g in grown:
        for p in ((g[0], g[1]), (g[2], g[1]), (g[2], g[3]), (g[0], g[3])):
            if free_point(p):
                nodes.append(p)
    dist = [math.inf] * len(nodes)
    back = [-1] * len(nodes)
    dist[0] = 0.0
    heap = [(0.0, 0)]
    done = set()
    while heap:
        d, i = heapq.heappop(heap)
        if i in done:
            continue
        done.add(i)
        if i == 1:
            break
        for j in range(len(nodes)):
            if j in done:
                continue
            step = math.dist(nodes[i], nodes[j])
            if d + step < dist[j] and segment_is_free(nodes[i], nodes[j], grown, free_box):
                dist[j] = d + step
                back[j] = i
                heapq.heappush(heap, (dist[j], j))
    if math.isinf(dist[1]):
        return math.inf, []
    path, k = [], 1
    while k != -1:
        path.append(nodes[k])
        k = back[k]
    return dist[1], path[::-1]


def shortest_path_length(start, goal, obstacles, bounds, radius: float) -> float:
    return shortest_path(start, goal, obstacles, bounds, radius)[0]
