"""The multiresolution partition of parti-game (``docs/navigation.md``): a kd-tree over
the world rectangle whose leaves are cells with never-reused integer ids.

A cell is the half-open box [x0, x1) × [y0, y1); the world's maximum edges are closed.
NEIGHS(i) are the cells sharing a boundary segment of positive length with i (corner contact
is not), kept up to date on every split and merge.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Partition"]

Box = tuple[float, float, float, float]


@dataclass
class _Node:
    box: Box
    parent: int | None = None
    children: tuple[int, int] | None = None  # node ids
    leaf_id: int | None = None


def _touch(a: Box, b: Box) -> bool:
    """Whether two boxes share a boundary segment of positive length."""
    overlap_x = min(a[2], b[2]) - max(a[0], b[0])
    overlap_y = min(a[3], b[3]) - max(a[1], b[1])
    if (a[2] == b[0] or b[2] == a[0]) and overlap_y > 0:
        return True
    return (a[3] == b[1] or b[3] == a[1]) and overlap_x > 0


@dataclass
class Partition:
    """Leaves tile ``bounds``; the optional ``goal`` rectangle is cut out as one leaf."""

    bounds: Box
    goal: Box | None = None
    _nodes: list[_Node] = field(default_factory=list)
    _leaf_node: dict[int, int] = field(default_factory=dict)
    _neighbours: dict[int, set[int]] = field(default_factory=dict)
    _next_id: int = 0
    goal_cell: int | None = None

    def __post_init__(self) -> None:
        self.bounds = tuple(float(v) for v in self.bounds)
        self._nodes = [_Node(self.bounds)]
        self._make_leaf(0)
        if self.goal is not None:
            self.goal = tuple(float(v) for v in self.goal)
            self.goal_cell = self._cut_out(self.goal)

    # ---- queries ---------------------------------------------------------------------------

    def leaves(self) -> dict[int, Box]:
        return {leaf: self._nodes[node].box for leaf, node in self._leaf_node.items()}

    def box(self, cell: int) -> Box:
        return self._nodes[self._leaf_node[cell]].box

    def centre(self, cell: int) -> tuple[float, float]:
        x0, y0, x1, y1 = self.box(cell)
        return (x0 + x1) / 2, (y0 + y1) / 2

    def neighbours(self, cell: int) -> set[int]:
        return set(self._neighbours[cell])

    def neighbour_lists(self, cells: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """For ``cells`` in order: how many neighbours each has, and all of them, concatenated
        (each cell's in no particular order): the planner's CSR arrays, without copies."""
        table = self._neighbours
        counts = np.fromiter(map(len, map(table.__getitem__, cells)), dtype=np.int64,
                             count=len(cells))
        flat = np.fromiter(itertools.chain.from_iterable(map(table.__getitem__, cells)),
                           dtype=np.int64, count=int(counts.sum()))
        return counts, flat

    @property
    def version(self) -> int:
        """Changes with every split and merge (leaf ids are never reused)."""
        return self._next_id

    def __len__(self) -> int:
        return len(self._leaf_node)

    def __contains__(self, cell: int) -> bool:
        return cell in self._leaf_node

    def locate(self, x: float, y: float) -> int:
        """The leaf holding (x, y); points outside the world are refused."""
        bx0, by0, bx1, by1 = self.bounds
        if not (bx0 <= x <= bx1 and by0 <= y <= by1):
            raise ValueError(f"({x}, {y}) lies outside the partition {self.bounds}")
        node = self._nodes[0]
        while node.children is not None:
            a, b = node.children
            ax0, ay0, ax1, ay1 = self._nodes[a].box
            inside_a = (ax0 <= x < ax1 or (x == ax1 == bx1)) and \
                (ay0 <= y < ay1 or (y == ay1 == by1))
            node = self._nodes[a] if inside_a else self._nodes[b]
        return node.leaf_id

    # ---- changes ---------------------------------------------------------------------------

    def split(self, cell: int) -> tuple[int, int]:
        """Halve a leaf across its longest side; return the two new leaf ids."""
        x0, y0, x1, y1 = self.box(cell)
        if x1 - x0 >= y1 - y0:
            mid = (x0 + x1) / 2
            return self._split_at(cell, 0, mid)
        mid = (y0 + y1) / 2
        return self._split_at(cell, 1, mid)

    def merge(self, a: int, b: int) -> int:
        """Collapse two sibling leaves into one new leaf; return its id."""
        na, nb = self._leaf_node[a], self._leaf_node[b]
        parent = self._nodes[na].parent
        if parent is None or parent != self._nodes[nb].parent:
            raise ValueError(f"cells {a} and {b} are not siblings")
        around = (self._neighbours[a] | self._neighbours[b]) - {a, b}
        for leaf, node in ((a, na), (b, nb)):
            for other in self._neighbours.pop(leaf):
                if other in self._neighbours:
                    self._neighbours[other].discard(leaf)
            del self._leaf_node[leaf]
            self._nodes[node].leaf_id = None
        self._nodes[parent].children = None
        new = self._make_leaf(parent)
        self._neighbours[new] = around
        for other in around:
            self._neighbours[other].add(new)
        return new

    def sibling(self, cell: int) -> int | None:
        """The other leaf under this leaf's parent, when both children are leaves."""
        parent = self._nodes[self._leaf_node[cell]].parent
        if parent is None:
            return None
        a, b = self._nodes[parent].children
        other = b if a == self._leaf_node[cell] else a
        return self._nodes[other].leaf_id

    # ---- internals -------------------------------------------------------------------------

    def _make_leaf(self, node: int) -> int:
        leaf = self._next_id
        self._next_id += 1
        self._nodes[node].leaf_id = leaf
        self._leaf_node[leaf] = node
        self._neighbours.setdefault(leaf, set())
        return leaf

    def _split_at(self, cell: int, axis: int, at: float) -> tuple[int, int]:
        node = self._leaf_node[cell]
        x0, y0, x1, y1 = self._nodes[node].box
        low: Box = (x0, y0, at, y1) if axis == 0 else (x0, y0, x1, at)
        high: Box = (at, y0, x1, y1) if axis == 0 else (x0, at, x1, y1)
        old = self._neighbours.pop(cell)
        del self._leaf_node[cell]
        self._nodes[node].leaf_id = None
        ids = []
        for box in (low, high):
            self._nodes.append(_Node(box, parent=node))
            ids.append(len(self._nodes) - 1)
        self._nodes[node].children = (ids[0], ids[1])
        a, b = self._make_leaf(ids[0]), self._make_leaf(ids[1])
        for other in old:
            self._neighbours[other].discard(cell)
        self._neighbours[a], self._neighbours[b] = set(), set()
        for leaf in (a, b):
            box = self.box(leaf)
            for other in old:
                if _touch(box, self.box(other)):
                    self._neighbours[leaf].add(other)
                    self._neighbours[other].add(leaf)
        self._neighbours[a].add(b)
        self._neighbours[b].add(a)
        return a, b

    def _cut_out(self, goal: Box) -> int:
        """Cut along the goal's sides until one leaf is exactly the goal."""
        gx0, gy0, gx1, gy1 = goal
        cell = self.locate((gx0 + gx1) / 2, (gy0 + gy1) / 2)
        for axis, at, keep_high in ((0, gx0, True), (0, gx1, False), (1, gy0, True),
                                    (1, gy1, False)):
            x0, y0, x1, y1 = self.box(cell)
            lo, hi = (x0, x1) if axis == 0 else (y0, y1)
            if lo < at < hi:
                low, high = self._split_at(cell, axis, at)
                cell = high if keep_high else low
        return cell
