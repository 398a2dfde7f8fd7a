"""The true world: obstacles present now, and the schedule of their changes."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from .scenario import Change, Obstacle, Rect

__all__ = ["World"]


class World:
    """Axis-aligned box obstacles inside a walled rectangle; Class 1 adds, Class 2 removes."""

    def __init__(self, bounds: Rect, obstacles: Iterable[Obstacle] = ()) -> None:
        self.bounds = bounds
        self._present: dict[str, Rect] = {o.id: o.rect for o in obstacles}
        self.version = 0
        self._boxes = self._stack()

    @property
    def present(self) -> dict[str, Rect]:
        return dict(self._present)

    @property
    def boxes(self) -> np.ndarray:
        """(k, 4) array of the boxes present, in insertion order."""
        return self._boxes

    def apply(self, change: Change) -> tuple[dict[str, Rect], tuple[str, ...]]:
        """Remove, then add; return (added, removed) as applied."""
        for oid in change.remove:
            del self._present[oid]
        added = {o.id: o.rect for o in change.add}
        self._present.update(added)
        self.version += 1
        self._boxes = self._stack()
        return added, tuple(change.remove)

    def _stack(self) -> np.ndarray:
        if not self._present:
            return np.empty((0, 4))
        return np.array(list(self._present.values()), dtype=np.float64)
