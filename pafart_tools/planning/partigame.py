"""Parti-game on the multiresolution partition: minimax planning, the step loop, the splitting of
losing cells [MA95] and the merging of cells where the world got simpler (docs/navigation.md).

The robot can only move straight and detect obstacles; ``Mover`` is that ability, in the true
world (real mode) or in the learned FART model with its security border gap (predictive mode,
POTF): both are a ``BoxWorldMover`` over different boxes.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Generator
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from ..geometry import disc_clearance
from .minimax import Outcomes, minimax_costs_arrays
from .partition import Partition

__all__ = ["Aim", "BoxWorldMover", "Mover", "NavigationResult", "Outcome", "PartiGame", "navigate",
           "step_loop"]

_EPS = 1e-9


class Mover(Protocol):
    def move(self, x: float, y: float, tx: float, ty: float, cell_box) -> tuple[float, float,
                                                                                  bool]:
        """Drive straight from (x, y) toward (tx, ty) until leaving ``cell_box``, reaching the
        target, or detecting an obstacle; return the new position and whether it got stuck."""


@dataclass
class BoxWorldMover:
    """Straight-line motion of a disc among axis-aligned boxes, stopping ``stop_distance`` short
    of contact (the robot's obstacle detection)."""

    boxes: np.ndarray
    bounds: tuple[float, float, float, float]
    radius: float
    stop_distance: float = 0.1
    travelled: float = 0.0
    ignore_touching: bool = False  # predictive mode: leave boxes the robot starts in

    def move(self, x, y, tx, ty, cell_box):
        dx, dy = tx - x, ty - y
        dist = math.hypot(dx, dy)
        if dist < _EPS:
            return x, y, False
        ux, uy = dx / dist, dy / dist
        # leave the cell: the smallest positive exit parameter, plus a hair to cross the edge
        exits = []
        for origin, d, lo, hi in ((x, ux, cell_box[0], cell_box[2]),
                                  (y, uy, cell_box[1], cell_box[3])):
            if d > 0:
                exits.append((hi - origin) / d)
            elif d < 0:
                exits.append((lo - origin) / d)
        leave = max(min(exits), 0.0) + 1e-6 if exits else math.inf
        boxes = self.boxes
        if self.ignore_touching and len(boxes):
            # the robot is here, so here is free: a box it starts in or on cannot hold it
            # (square-grown boxes overreach at corners, where the real robot may stand)
            r = self.radius + 1e-9
            inside = (boxes[:, 0] - r <= x) & (x <= boxes[:, 2] + r) & \
                (boxes[:, 1] - r <= y) & (y <= boxes[:, 3] + r)
            boxes = boxes[~inside]
        free = disc_clearance((x, y), math.atan2(uy, ux), self.radius, boxes,
                              self.bounds) - self.stop_distance
        step = min(dist, leave)
        stuck = free < step
        if stuck:
            step = max(free, 0.0)
        self.travelled += step
        return x + step * ux, y + step * uy, stuck


@dataclass
class NavigationResult:
    success: bool
    path: list[tuple[float, float]]
    aims: int
    splits: int
    stuck: int
    reason: str = ""


@dataclass
class PartiGame:
    """The parti-game world model: partition P and outcome database D."""

    bounds: tuple[float, float, float, float]
    goal: tuple[float, float, float, float]
    min_cell_size: float = 0.1
    unit_cost: bool = False
    initial_splits: int = 0  # the initial partition: every cell but the goal halved this often
    partition: Partition = field(init=False)
    outcomes: Outcomes = field(default_factory=Outcomes)
    real_stuck: set[tuple[float, float]] = field(default_factory=set)
    _graph_cache: tuple | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self.partition = Partition(self.bounds, self.goal)
        for _ in range(self.initial_splits):
            for c, (x0, y0, x1, y1) in sorted(self.partition.leaves().items()):
                if c != self.goal_cell and max(x1 - x0, y1 - y0) / 2 >= self.min_cell_size:
                    self.partition.split(c)

    @property
    def goal_cell(self) -> int:
        return self.partition.goal_cell

    def cost(self, i: int, k: int) -> float:
        """c(i, k): distance between cell centres (or 1 with ``unit_cost``)."""
        if self.unit_cost:
            return 0.0 if i == k else 1.0
        (xi, yi), (xk, yk) = self.partition.centre(i), self.partition.centre(k)
        dx, dy = xi - xk, yi - yk
        return math.sqrt(dx * dx + dy * dy)

    def values(self) -> dict[int, float]:
        """J_WC for every cell (``minimax_costs`` in numba, over arrays kept per partition)."""
        cells, index_of, ptr, neighbours, centres = self._graph()
        J = minimax_costs_arrays(index_of, ptr, neighbours, centres, self.outcomes.triples(),
                                 int(index_of[self.goal_cell]), self.unit_cost)
        return dict(zip(cells, J.tolist(), strict=True))

    def _graph(self) -> tuple:
        """The partition as arrays: cell ids, id -> index, neighbour CSR, centres."""
        part = self.partition
        if self._graph_cache is None or self._graph_cache[0] != part.version:
            leaves = part.leaves()
            cells = sorted(leaves)
            index_of = np.full(part.version, -1, dtype=np.int64)
            index_of[cells] = np.arange(len(cells))
            counts, flat = part.neighbour_lists(cells)
            ptr = np.zeros(len(cells) + 1, dtype=np.int64)
            np.cumsum(counts, out=ptr[1:])
            neighbours = index_of[flat]
            boxes = np.fromiter(itertools.chain.from_iterable(map(leaves.__getitem__, cells)),
                                dtype=np.float64, count=4 * len(cells)).reshape(-1, 4)
            centres = np.column_stack([(boxes[:, 0] + boxes[:, 2]) / 2,
                                       (boxes[:, 1] + boxes[:, 3]) / 2])  # as Partition.centre
            self._graph_cache = (part.version, (cells, index_of, ptr, neighbours, centres))
        return self._graph_cache[1]

    def action_value(self, i: int, j: int, J: dict[int, float]) -> float:
        ks = self.outcomes.get(i, j)
        if i in ks:
            return math.inf
        return max(self.cost(i, k) + J[k] for k in ks)

    def choose(self, i: int, J: dict[int, float]) -> int | None:
        """The neighbour with the best worst outcome (ties: lower J, then lower id)."""
        best = None
        for j in sorted(self.partition.neighbours(i)):
            key = (self.action_value(i, j, J), J[j], j)
            if best is None or key < best:
                best = key
        return None if best is None or math.isinf(best[0]) else best[2]

    def split_losing(self, J: dict[int, float]) -> list[int]:
        """[MA95]: split the losing cells that border non-losing ones, and those neighbours
        (never the goal, never below ``min_cell_size``); forget their outcomes."""
        losing = {c for c, v in J.items() if math.isinf(v)}
        border = {c for c in losing
                  if any(not math.isinf(J[n]) for n in self.partition.neighbours(c))}
        targets = set(border)
        for c in border:
            targets |= {n for n in self.partition.neighbours(c) if not math.isinf(J[n])}
        targets.discard(self.goal_cell)
        split = []
        for c in sorted(targets):
            x0, y0, x1, y1 = self.partition.box(c)
            if max(x1 - x0, y1 - y0) / 2 < self.min_cell_size:
                continue
            self.partition.split(c)
            split.append(c)
        self.outcomes.forget(split)
        return split

    def forget_regions(self, regions: list[tuple], stuck_reach: float) -> None:
        """The model changed in ``regions`` (FARs removed or shrunk): forget the outcomes of
        the cells meeting them, and the real stuck points within ``stuck_reach`` of them."""
        self.outcomes.forget([c for c, box in self.partition.leaves().items()
                              if _meets_any(box, regions)])
        self.real_stuck = {p for p in self.real_stuck
                           if not _meets_any((*p, *p), regions, stuck_reach)}

    def merge_free(self, blocked: Callable[[tuple], bool],
                   regions: list[tuple] | None = None) -> list[int]:
        """Dynamic cell merging: collapse sibling leaves (neither the goal) whose joint box no
        obstacle meets (``blocked(box)``) and that hold no real stuck outcome; repeat until
        nothing merges. With ``regions`` (where FARs were removed or shrunk), only pairs whose
        box meets one of them merge: the paper's "local" merging. Returns the new cells;
        outcomes naming the old ones are forgotten."""
        merged = []
        changed = True
        while changed:
            changed = False
            for c in sorted(self.partition.leaves()):
                if c not in self.partition or c == self.goal_cell:
                    continue
                s = self.partition.sibling(c)
                if s is None or s == self.goal_cell:
                    continue
                a, b = self.partition.box(c), self.partition.box(s)
                box = (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))
                if regions is not None and not _meets_any(box, regions):
                    continue
                if blocked(box) or any(box[0] <= x <= box[2] and box[1] <= y <= box[3]
                                       for x, y in self.real_stuck):
                    continue
                self.outcomes.forget([c, s])
                merged.append(self.partition.merge(c, s))
                changed = True
        return merged


def _meets_any(box, regions, grow: float = 0.0) -> bool:
    """Whether the closed ``box`` meets one of the closed ``regions`` grown by ``grow``."""
    return any(r[0] - grow <= box[2] and box[0] <= r[2] + grow
               and r[1] - grow <= box[3] and box[1] <= r[3] + grow for r in regions)


class Aim(NamedTuple):
    """One aim of the step loop: from ``start`` in ``cell`` toward the centre of ``neighbour``,
    leaving the cell's box ``cell_box``."""

    cell: int
    neighbour: int
    start: tuple[float, float]
    target: tuple[float, float]
    cell_box: tuple[float, float, float, float]


# What the robot reports after an aim: where it is (as it believes) and whether it got stuck.
Outcome = tuple[float, float, bool]


def step_loop(game: PartiGame, start: tuple[float, float], max_aims: int = 2000,
              real: bool = True,
              before_aim: Callable[[float, float], str | None] | None = None,
              expired: Callable[[], bool] | None = None
              ) -> Generator[Aim, Outcome, NavigationResult]:
    """The parti-game step loop from ``start`` to the goal cell, as a generator: it yields each
    ``Aim`` and is sent back the ``Outcome``; its return value is the ``NavigationResult``.
    Plan, aim at a neighbour, record the outcome, split when the current cell is losing; fails
    (no hang) when nothing can split, after ``max_aims`` aims, or once ``expired()``.

    The one loop of both modes: predictive runs drive it with a ``BoxWorldMover``
    (``navigate``), the robot with its real motion (``planning.navigator``), which also
    passes ``before_aim(x, y)`` (POTF and merging: a reason to give up, or None). Positions outside
    the partition (odometry drift) are located at the nearest point of its bounds.
    """
    x, y = start
    path = [(x, y)]
    aims = splits = stuck = 0
    part = game.partition
    x0, y0, x1, y1 = game.bounds

    def cell() -> int:
        return part.locate(min(max(x, x0), x1), min(max(y, y0), y1))

    def result(success: bool, reason: str = "") -> NavigationResult:
        return NavigationResult(success, path, aims, splits, stuck, reason)

    while True:
        if expired is not None and expired():
            return result(False, "time limit")
        if aims >= max_aims:
            return result(False, "aim limit")
        i = cell()
        if i == game.goal_cell:
            return result(True)
        if before_aim is not None:
            reason = before_aim(x, y)
            if reason:
                return result(False, reason)
            i = cell()  # merging may have changed the cells
        J = game.values()
        if math.isinf(J[i]):
            done = game.split_losing(J)
            if not done:
                return result(False, "nothing to split")
            splits += len(done)
            continue
        j = game.choose(i, J)
        if j is None:
            return result(False, "no action")
        x, y, got_stuck = yield Aim(i, j, (x, y), part.centre(j), part.box(i))
        aims += 1
        path.append((x, y))
        k = cell()
        if got_stuck:
            stuck += 1
            if real:
                game.real_stuck.add((x, y))
        game.outcomes.add(i, j, k)


def navigate(game: PartiGame, start: tuple[float, float], mover: Mover,
             max_aims: int = 2000, real: bool = True) -> NavigationResult:
    """``step_loop`` driven by ``mover`` (a predictive run of POTF, or a whole simulated
    navigation among known boxes)."""
    loop = step_loop(game, start, max_aims, real)
    try:
        aim = next(loop)
        while True:
            aim = loop.send(mover.move(*aim.start, *aim.target, aim.cell_box))
    except StopIteration as done:
        return done.value
