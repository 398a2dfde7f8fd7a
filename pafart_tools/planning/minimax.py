"""Parti-game's outcome database and its minimax shortest path J_WC (docs/navigation.md)."""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
from numba import njit

__all__ = ["Outcomes", "minimax_costs", "minimax_costs_arrays"]


@dataclass
class Outcomes:
    """(i, j) -> the cells k reached when aiming from cell i at neighbour j (a dict used as a
    set that keeps the order they were first seen in).

    With no record, OUTCOMES(i, j) = {j}: the optimistic assumption. Deviation from
    the origin design: a record keeps the outcome only, not its source or the FAR ids that
    blocked the motion; when FARs are removed, ``PartiGame.forget_regions`` forgets the records
    of the cells meeting them instead of the records those FARs blocked.
    """

    records: dict[tuple[int, int], dict[int, None]] = field(default_factory=dict)
    _triples: np.ndarray = field(default_factory=lambda: np.empty((64, 3), dtype=np.int64),
                                 repr=False)
    _n_triples: int = field(default=0, repr=False)

    def get(self, i: int, j: int) -> set[int]:
        seen = self.records.get((i, j))
        return set(seen) if seen else {j}

    def add(self, i: int, j: int, k: int) -> None:
        bucket = self.records.setdefault((i, j), {})
        if k not in bucket:
            bucket[k] = None
            self._append(i, j, k)

    def triples(self) -> np.ndarray:
        """(n, 3) int64 rows (i, j, k), one per distinct recorded outcome: the array form
        ``minimax_costs_arrays`` reads, kept up to date as outcomes are added."""
        return self._triples[: self._n_triples]

    def _append(self, i: int, j: int, k: int) -> None:
        if self._n_triples == len(self._triples):
            self._triples = np.concatenate([self._triples, np.empty_like(self._triples)])
        self._triples[self._n_triples] = (i, j, k)
        self._n_triples += 1

    def forget(self, cells: Iterable[int]) -> None:
        """Drop every record that names one of ``cells`` (after a split or a merge)."""
        gone = set(cells)
        self.records = {
            (i, j): ks for (i, j), ks in self.records.items()
            if i not in gone and j not in gone and not gone.intersection(ks)
        }
        self._n_triples = 0
        for (i, j), ks in self.records.items():
            for k in ks:
                self._append(i, j, k)


def minimax_costs(cells: Iterable[int], neighbours: Callable[[int], Iterable[int]],
                  outcomes: Outcomes, goal: int,
                  cost: Callable[[int, int], float]) -> dict[int, float]:
    """J_WC(i): the worst-case cost to the goal, Dijkstra-like from the goal.

    An action (i, j) is ready once every outcome k is final; its value is max over k of
    c(i, k) + J[k]; J[i] is the least ready value. An action with i among its outcomes (stuck)
    is never ready. Cells never reached keep J = inf (losing).
    """
    cells = list(cells)
    J = dict.fromkeys(cells, math.inf)
    J[goal] = 0.0
    waiting: dict[int, list[tuple[int, int]]] = {}  # k -> actions (i, j) with k an outcome
    pending: dict[tuple[int, int], int] = {}  # action -> outcomes not yet final
    for i in cells:
        for j in neighbours(i):
            ks = outcomes.get(i, j)
            if i in ks:
                continue
            pending[i, j] = len(ks)
            for k in ks:
                waiting.setdefault(k, []).append((i, j))
    final: set[int] = set()
    heap = [(0.0, goal)]
    while heap:
        value, k = heapq.heappop(heap)
        if k in final or value > J[k]:
            continue
        final.add(k)
        for i, j in waiting.get(k, ()):
            pending[i, j] -= 1
            if pending[i, j] or i in final:
                continue
            worst = max(cost(i, m) + J[m] for m in outcomes.get(i, j))
            if worst < J[i]:
                J[i] = worst
                heapq.heappush(heap, (worst, i))
    return J


@njit(cache=True)
def _cost(centres, a, b, unit_cost):
    if unit_cost:
        return 0.0 if a == b else 1.0
    dx, dy = centres[a, 0] - centres[b, 0], centres[a, 1] - centres[b, 1]
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def minimax_costs_arrays(index_of, ptr, neighbours, centres, triples, goal, unit_cost):
    """``minimax_costs`` on array-coded games, in numba: the same J_WC, number for number.

    Cells are 0..n−1 with ``centres`` (n, 2); cell a's neighbours are
    ``neighbours[ptr[a]:ptr[a + 1]]``; ``triples`` holds recorded outcomes (i, j, k) by cell id,
    mapped to indices by ``index_of``. The cost is the centre distance sqrt(dx² + dy²) (or 1),
    as ``PartiGame.cost`` computes it.
    """
    n = ptr.shape[0] - 1
    m = ptr[n]
    owner = np.empty(m, dtype=np.int64)
    for a in range(n):
        owner[ptr[a]:ptr[a + 1]] = a
    # Recorded outcomes, grouped by action; an action without a record has outcome {j}.
    slot = np.full(triples.shape[0], -1, dtype=np.int64)
    recorded = np.zeros(m + 1, dtype=np.int64)
    for r in range(triples.shape[0]):
        a, b = index_of[triples[r, 0]], index_of[triples[r, 1]]
        for q in range(ptr[a], ptr[a + 1]):
            if neighbours[q] == b:
                slot[r] = q
                recorded[q + 1] += 1
                break
    out_ptr = np.zeros(m + 1, dtype=np.int64)
    for q in range(m):
        out_ptr[q + 1] = out_ptr[q] + max(recorded[q + 1], 1)
    outs = np.empty(out_ptr[m], dtype=np.int64)
    fill = out_ptr[:-1].copy()
    for q in range(m):
        if recorded[q + 1] == 0:  # its one outcome, and no record will come to its slot
            outs[out_ptr[q]] = neighbours[q]
    for r in range(triples.shape[0]):
        q = slot[r]
        if q >= 0:
            outs[fill[q]] = index_of[triples[r, 2]]
            fill[q] += 1
    # Ready counts, and for each cell the actions waiting for it; stuck actions never wait.
    pending = np.zeros(m, dtype=np.int64)
    wait_count = np.zeros(n + 1, dtype=np.int64)
    for q in range(m):
        stuck = False
        for t in range(out_ptr[q], out_ptr[q + 1]):
            stuck = stuck or outs[t] == owner[q]
        if stuck:
            pending[q] = -1
            continue
        pending[q] = out_ptr[q + 1] - out_ptr[q]
        for t in range(out_ptr[q], out_ptr[q + 1]):
            wait_count[outs[t] + 1] += 1
    for c in range(n):
        wait_count[c + 1] += wait_count[c]
    waiting = np.empty(wait_count[n], dtype=np.int64)
    fill = wait_count[:-1].copy()
    for q in range(m):
        if pending[q] > 0:
            for t in range(out_ptr[q], out_ptr[q + 1]):
                waiting[fill[outs[t]]] = q
                fill[outs[t]] += 1
    J = np.full(n, np.inf)
    final = np.zeros(n, dtype=np.bool_)
    J[goal] = 0.0
    heap = [(0.0, goal)]
    while len(heap):
        value, k = heapq.heappop(heap)
        if final[k] or value > J[k]:
            continue
        final[k] = True
        for w in range(wait_count[k], wait_count[k + 1]):
            q = waiting[w]
            pending[q] -= 1
            i = owner[q]
            if pending[q] or final[i]:
                continue
            worst = -np.inf
            for t in range(out_ptr[q], out_ptr[q + 1]):
                worst = max(worst, _cost(centres, i, outs[t], unit_cost) + J[outs[t]])
            if worst < J[i]:
                J[i] = worst
                heapq.heappush(heap, (worst, i))
    return J

