"""Parti-game's outcome database and its minimax shortest path J_WC (navigation.md)."""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

__all__ = ["Outcomes", "minimax_costs"]


@dataclass
class Outcomes:
    """(i, j) -> {k: count}: the cells reached when aiming from cell i at neighbour j.

    With no record, OUTCOMES(i, j) = {j}: the optimistic assumption.
    """

    records: dict[tuple[int, int], dict[int, int]] = field(default_factory=dict)

    def get(self, i: int, j: int) -> set[int]:
        seen = self.records.get((i, j))
        return set(seen) if seen else {j}

    def add(self, i: int, j: int, k: int) -> None:
        bucket = self.records.setdefault((i, j), {})
        bucket[k] = bucket.get(k, 0) + 1

    def forget(self, cells: Iterable[int]) -> None:
        """Drop every record that names one of ``cells`` (after a split or a merge)."""
        gone = set(cells)
        self.records = {
            (i, j): ks for (i, j), ks in self.records.items()
            if i not in gone and j not in gone and not gone.intersection(ks)
        }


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
