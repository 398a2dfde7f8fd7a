"""Navigation foundations (docs/navigation.md, invariants 1–3) and the reference shortest path."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pafart_tools.planning import Outcomes, Partition, minimax_costs, shortest_path_length
from pafart_tools.planning.optimal import segment_is_free
from pafart_tools.planning.partigame import BoxWorldMover, PartiGame, navigate
from pafart_tools.planning.partition import _touch

BOUNDS = (0.0, 0.0, 7.2, 7.0)
GOAL = (6.2, 6.0, 6.8, 6.6)


def _check_partition(part: Partition, rng: np.random.Generator) -> None:
    leaves = part.leaves()
    area = sum((b[2] - b[0]) * (b[3] - b[1]) for b in leaves.values())
    assert math.isclose(area, 7.2 * 7.0, rel_tol=1e-12)
    points = np.column_stack([rng.uniform(0, 7.2, 300), rng.uniform(0, 7.0, 300)])
    points = np.vstack([points, [[7.2, 7.0], [0.0, 0.0], [7.2, 3.3]]])
    for x, y in points:
        holders = [c for c, (x0, y0, x1, y1) in leaves.items()
                   if (x0 <= x < x1 or x == x1 == 7.2) and (y0 <= y < y1 or y == y1 == 7.0)]
        assert holders == [part.locate(x, y)]  # disjoint, covering, and locate agrees
    for c in leaves:
        brute = {o for o in leaves if o != c and _touch(leaves[c], leaves[o])}
        assert part.neighbours(c) == brute
        assert all(c in part.neighbours(o) for o in brute)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), ops=st.lists(st.booleans(), min_size=1, max_size=60))
def test_partition_tiles_and_neighbours_after_splits_and_merges(seed: int, ops: list) -> None:
    rng = np.random.default_rng(seed)
    part = Partition(BOUNDS, GOAL)
    assert part.box(part.goal_cell) == GOAL
    for split in ops:
        cells = sorted(part.leaves())
        if split or len(cells) < 3:
            cell = int(rng.choice(cells))
            before = len(part)
            part.split(cell)
            assert len(part) == before + 1 and cell not in part
        else:
            pairs = [(c, part.sibling(c)) for c in cells if part.sibling(c) is not None]
            if pairs:
                a, b = pairs[int(rng.integers(len(pairs)))]
                new = part.merge(a, b)
                assert new not in cells and a not in part and b not in part
    _check_partition(part, rng)


def _value_iteration(cells, neighbours, outcomes, goal, cost):
    J = dict.fromkeys(cells, math.inf)
    J[goal] = 0.0
    for _ in range(10 * len(cells) + 10):
        changed = False
        for i in cells:
            if i == goal:
                continue
            best = math.inf
            for j in neighbours(i):
                ks = outcomes.get(i, j)
                if i in ks:
                    continue
                best = min(best, max(cost(i, k) + J[k] for k in ks))
            if best < J[i]:
                J[i], changed = best, True
        if not changed:
            break
    return J


@settings(max_examples=100, deadline=None)
@given(n=st.integers(2, 12), seed=st.integers(0, 2**31 - 1))
def test_minimax_equals_value_iteration(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    cells = list(range(n))
    adjacency = {c: set() for c in cells}
    for a in cells:
        for b in cells:
            if a < b and rng.random() < 0.4:
                adjacency[a].add(b)
                adjacency[b].add(a)
    outcomes = Outcomes()
    for (i, js) in adjacency.items():
        for j in js:
            for _ in range(int(rng.integers(0, 3))):
                outcomes.add(i, j, int(rng.choice(cells)))
    weights = rng.uniform(0.1, 2.0, (n, n))

    def cost(i, k):
        return float(weights[i, k])

    got = minimax_costs(cells, lambda c: adjacency[c], outcomes, 0, cost)
    expected = _value_iteration(cells, lambda c: adjacency[c], outcomes, 0, cost)
    for c in cells:
        assert (math.isinf(got[c]) and math.isinf(expected[c])) or \
            math.isclose(got[c], expected[c], rel_tol=1e-12)


def test_stuck_actions_are_never_chosen() -> None:
    outcomes = Outcomes()
    outcomes.add(1, 0, 1)  # aiming 1 -> 0 got stuck in 1
    J = minimax_costs([0, 1, 2], lambda c: {0: {1, 2}, 1: {0, 2}, 2: {0, 1}}[c], outcomes, 0,
                      lambda i, k: 1.0)
    assert J[1] == 2.0  # via cell 2, not the stuck action
    outcomes.forget([1])
    assert outcomes.get(1, 0) == {0}


def _grid_dijkstra(start, goal, obstacles, bounds, radius, step=0.02):
    """16-neighbour Dijkstra over a 2 cm lattice of free points (the cross-check)."""
    r = radius
    grown = np.asarray(obstacles, dtype=np.float64).reshape(-1, 4) + np.array([-r, -r, r, r])
    x0, y0, x1, y1 = bounds
    free_box = (x0 + r, y0 + r, x1 - r, y1 - r)
    nx = round((free_box[2] - free_box[0]) / step) + 1
    ny = round((free_box[3] - free_box[1]) / step) + 1
    xs = free_box[0] + step * np.arange(nx)
    ys = free_box[1] + step * np.arange(ny)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    ok = np.ones((nx, ny), dtype=bool)
    for g in grown:
        ok &= ~((g[0] < X) & (g[2] > X) & (g[1] < Y) & (g[3] > Y))
    moves = [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)]
    moves += [(-a, -b) for a, b in moves]
    s = (round((start[0] - xs[0]) / step), round((start[1] - ys[0]) / step))
    t = (round((goal[0] - xs[0]) / step), round((goal[1] - ys[0]) / step))
    dist = {s: 0.0}
    heap = [(0.0, s)]
    while heap:
        d, (i, j) = heapq.heappop(heap)
        if (i, j) == t:
            return d + math.dist((xs[i], ys[j]), goal) + math.dist((xs[s[0]], ys[s[1]]), start)
        if d > dist[i, j]:
            continue
        for a, b in moves:
            u, v = i + a, j + b
            if not (0 <= u < nx and 0 <= v < ny and ok[u, v]):
                continue
            if abs(a) + abs(b) == 3 and not segment_is_free((xs[i], ys[j]), (xs[u], ys[v]),
                                                            grown, free_box):
                continue
            nd = d + step * math.hypot(a, b)
            if nd < dist.get((u, v), math.inf):
                dist[u, v] = nd
                heapq.heappush(heap, (nd, (u, v)))
    return math.inf


def test_optimal_length_matches_a_fine_grid() -> None:
    bounds = (0.0, 0.0, 3.0, 2.4)
    obstacles = [(1.0, 0.0, 1.3, 1.6), (1.9, 0.9, 2.2, 2.4), (0.3, 1.9, 0.6, 2.1)]
    start, goal = (0.4, 0.4), (2.7, 2.0)
    exact = shortest_path_length(start, goal, obstacles, bounds, 0.2)
    grid = _grid_dijkstra(start, goal, obstacles, bounds, 0.2)
    assert exact <= grid + 1e-9
    assert grid <= exact * 1.02


def test_optimal_length_straight_and_blocked() -> None:
    assert math.isclose(shortest_path_length((1, 1), (5, 1), [], BOUNDS, 0.25), 4.0)
    wall = [(3.0, 0.0, 3.2, 7.0)]
    assert math.isinf(shortest_path_length((1, 1), (5, 1), wall, BOUNDS, 0.25))
    gap = [(3.0, 0.0, 3.2, 5.0)]
    around = shortest_path_length((1, 1), (5, 1), gap, BOUNDS, 0.25)
    corner = (3.2 + 0.25, 5.25)
    expected = math.dist((1, 1), (2.75, 5.25)) + 0.7 + math.dist(corner, (5, 1))
    assert math.isclose(around, expected, rel_tol=1e-12)


# ---- parti-game: the step loop, splitting and merging --------------------------------------

WALL = np.array([[3.0, 0.0, 3.4, 5.0]])


def test_splits_touch_only_the_border_of_losing_cells() -> None:
    game = PartiGame(BOUNDS, GOAL, min_cell_size=0.1)
    rng = np.random.default_rng(3)
    for _ in range(40):  # random stuck outcomes make cells lose
        cells = sorted(game.partition.leaves())
        i = int(rng.choice(cells))
        for j in game.partition.neighbours(i):
            game.outcomes.add(i, j, i)
        J = game.values()
        losing = {c for c, v in J.items() if math.isinf(v)}
        border = {c for c in losing
                  if any(not math.isinf(J[n]) for n in game.partition.neighbours(c))}
        allowed = border | {n for c in border for n in game.partition.neighbours(c)
                            if not math.isinf(J[n])}
        before = len(game.partition)
        split = game.split_losing(J)
        assert set(split) <= allowed
        assert game.goal_cell not in split and game.goal_cell in game.partition
        assert len(game.partition) == before + len(split)
        assert not any(i in split or j in split for (i, j) in game.outcomes.records)


def test_goal_reached_around_a_wall_and_learned_for_later_trials() -> None:
    game = PartiGame(BOUNDS, GOAL, min_cell_size=0.1)
    lengths, splits = [], []
    for _ in range(3):
        mover = BoxWorldMover(WALL, BOUNDS, 0.25)
        result = navigate(game, (0.6, 0.6), mover)
        assert result.success
        lengths.append(mover.travelled)
        splits.append(result.splits)
    assert splits[0] > 0 and splits[1] == splits[2] == 0  # the partition is learned
    assert lengths[2] <= lengths[0]
    # the path never crosses the wall
    for x, y in navigate(game, (0.6, 0.6), BoxWorldMover(WALL, BOUNDS, 0.25)).path:
        assert not (3.0 - 0.25 < x < 3.4 + 0.25 and y < 5.0 + 0.25 - 1e-6)


def test_enclosed_goal_fails_without_hanging() -> None:
    walls = np.array([[5.8, 5.6, 7.2, 5.8], [5.8, 5.6, 6.0, 7.0]])
    game = PartiGame(BOUNDS, GOAL, min_cell_size=0.5)
    result = navigate(game, (0.6, 0.6), BoxWorldMover(walls, BOUNDS, 0.25), max_aims=3000)
    assert not result.success and result.reason in ("nothing to split", "aim limit")


def test_cells_merge_where_nothing_blocks() -> None:
    game = PartiGame(BOUNDS, GOAL, min_cell_size=0.1)
    navigate(game, (0.6, 0.6), BoxWorldMover(WALL, BOUNDS, 0.25), real=False)
    before = len(game.partition)

    def blocked(box, walls=WALL) -> bool:
        return bool(((walls[:, 0] < box[2]) & (walls[:, 2] > box[0]) & (walls[:, 1] < box[3])
                     & (walls[:, 3] > box[1])).any())

    merged = game.merge_free(blocked)
    assert merged and len(game.partition) < before
    assert game.goal_cell in game.partition
    _check_partition(game.partition, np.random.default_rng(0))
    # with the wall gone, everything but the goal's own cuts collapses
    game.merge_free(lambda box: False)
    assert len(game.partition) <= 5


def test_initial_partition_halves_every_cell_but_the_goal() -> None:
    plain = PartiGame((0.0, 0.0, 7.2, 7.0), GOAL)
    game = PartiGame((0.0, 0.0, 7.2, 7.0), GOAL, initial_splits=2)
    assert len(game.partition) == 1 + 4 * (len(plain.partition) - 1)
    assert game.partition.box(game.goal_cell) == GOAL
    area = sum((b[2] - b[0]) * (b[3] - b[1]) for b in game.partition.leaves().values())
    assert area == pytest.approx(7.2 * 7.0)


@settings(max_examples=60, deadline=None)
@given(splits=st.integers(0, 60), seed=st.integers(0, 2**31 - 1), unit=st.booleans())
def test_array_minimax_equals_the_reference(splits: int, seed: int, unit: bool) -> None:
    """PartiGame.values (numba, arrays) gives minimax_costs's J_WC exactly, on random
    partitions with random outcomes (stuck ones included, and records of pairs that are no
    action)."""
    rng = np.random.default_rng(seed)
    game = PartiGame((0.0, 0.0, 7.2, 7.0), GOAL, min_cell_size=0.01, unit_cost=unit)
    for _ in range(splits):
        cells = [c for c in game.partition.leaves() if c != game.goal_cell]
        game.partition.split(int(rng.choice(cells)))
    cells = sorted(game.partition.leaves())
    for i in cells:
        for j in sorted(game.partition.neighbours(i)):
            for _ in range(int(rng.integers(0, 3))):
                game.outcomes.add(i, j, int(rng.choice([i, j, *cells])))
    for _ in range(int(rng.integers(0, 4))):  # records of pairs that are not neighbours:
        i, j = (int(c) for c in rng.choice(cells, 2))  # no action, ignored by both
        if j != i and j not in game.partition.neighbours(i):
            game.outcomes.add(i, j, int(rng.choice(cells)))
    if splits:
        game.outcomes.forget([int(rng.choice(cells))])
    expected = minimax_costs(cells, game.partition.neighbours, game.outcomes, game.goal_cell,
                             game.cost)
    assert game.values() == expected



def test_plan_evaluation_judges_the_plan_in_the_true_world() -> None:
    """A wall with a gap at its top between start and goal: planned on a map that knows the
    wall, the plan goes round it and is collision-free and no shorter than the true shortest
    path; planned on an empty map it goes straight through the wall, and is judged a collision."""
    from pafart_tools.planning.evaluate import evaluate_plan

    bounds, gap = (0.0, 0.0, 4.0, 4.0), 0.25
    wall = np.array([[1.8, 0.0, 2.2, 3.0]])
    start, goal = (0.5, 0.5), (3.2, 0.3, 3.8, 0.9)
    knows = evaluate_plan(wall, start, goal, bounds, gap, wall)
    assert knows["plan_success"] and knows["plan_collision_free"]
    to_goal = shortest_path_length(start, (3.2, 0.5), wall, bounds, gap)  # to the region's edge
    assert knows["plan_length"] >= to_goal - 1e-6 and knows["plan_length"] > 5.0
    blind = evaluate_plan(np.empty((0, 4)), start, goal, bounds, gap, wall)
    assert blind["plan_success"] and not blind["plan_collision_free"]
    assert blind["plan_length"] < 3.5


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6), st.integers(0, 6)),
                max_size=200),
       st.sets(st.integers(0, 6), max_size=3))
def test_outcome_triples_are_the_records_exactly(adds, forget) -> None:
    """The array minimax_costs_arrays reads holds one row per distinct recorded outcome, no
    more (from the first add, through growth past its buffer and after forgetting)."""
    outcomes = Outcomes()
    assert outcomes.triples().shape == (0, 3)
    for i, j, k in adds:
        outcomes.add(i, j, k)
    expected = {(i, j, k) for i, j, k in adds}
    assert sorted(map(tuple, outcomes.triples().tolist())) == sorted(expected)
    outcomes.forget(forget)
    kept = {(i, j, k) for (i, j), ks in outcomes.records.items() for k in ks}
    pairs_hit = {(i, j) for i, j, k in expected if {i, j, k} & forget}
    assert kept == {(i, j, k) for i, j, k in expected if (i, j) not in pairs_hit}
    assert sorted(map(tuple, outcomes.triples().tolist())) == sorted(kept)


def test_outcomes_repr_shows_the_records_not_the_array_kept_beside_them() -> None:
    outcomes = Outcomes()
    outcomes.add(1, 2, 3)
    text = repr(outcomes)
    assert "records={(1, 2): {3: None}}" in text and "_triples" not in text and \
        "_n_triples" not in text
