"""PAFARTNA and FARTNA as map models: one scan in, map events out, online and offline.

* ``pafartna``: PAFARTNA learning of laser and IR points (Section II) with the removal perception
  of Section V (CP, shrinking CDU, CDC split);
* ``fartna``: the same learner with removal perception off (the 1999 method).

Both are registered in :mod:`pafart_tools.models` like any other model. FARs carry stable ids
(``far_ids``): the PAFARTNA category index changes when eq. (6) moves the last category into a
pruned slot, the id does not.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numba import njit

from .fart import PAFARTNA
from .geometry import Scaling, box_minus
from .models import MapEvent
from .perception import (
    PRUNE,
    SPLIT,
    PerceptionParams,
    removal_decisions,
    scan_points_unit,
    sensor_pose,
)
from .settings import apply_settings, check_ranges
from .types import Pose2D, Step

__all__ = ["LearnerParams", "MapLearner", "fartna", "pafartna"]


# name -> (lowest, highest, the range as the error states it); "(" / ")" exclude the bound.
PARAMETER_RANGES: dict[str, tuple[float, float, str]] = {
    "max_far_size": (0.0, 100.0, "(0, 100] m"),
    "rho": (-math.inf, 1.0, "[0, 1], or < 0 to derive it from max_far_size"),
    "alpha": (0.0, 1e3, "(0, 1000]"),
    "margin": (0.0, 100.0, "[0, 100] m"),
    "min_range": (0.0, 100.0, "[0, 100] m"),
    "filter_distance": (0.0, 10.0, "(0, 10] m"),
    "removal_margin": (0.0, 10.0, "[0, 10] m"),
    "min_cut": (0.0, 10.0, "[0, 10] m"),
    "sector_deg": (0.0, 180.0, "(0, 180] degrees"),
    "perceptual_range": (0.0, 1000.0, "(0, 1000] m"),
}


@dataclass(frozen=True)
class LearnerParams:
    """The PAFARTNA/FARTNA parameters; ``pafart replay --set name=value`` sets any of them."""

    max_far_size: float = 0.6  # m: bound on width + height of a FAR, gives the vigilance
    rho: float = -1.0  # vigilance; < 0 means derived from max_far_size
    alpha: float = 0.001
    margin: float = 0.5  # m around the world bounds that FART space covers
    use_ir: bool = True
    preserve_order: bool = False  # prune with eq. (8) instead of (6)-(7)
    # perception (Section V), defaults and meaning in PerceptionParams
    min_range: float = PerceptionParams.min_range
    filter_isolated: bool = PerceptionParams.filter_isolated
    filter_median: bool = PerceptionParams.filter_median
    filter_distance: float = PerceptionParams.filter_distance
    removal_margin: float = PerceptionParams.removal_margin
    min_cut: float = PerceptionParams.min_cut
    sector_deg: float = PerceptionParams.sector_deg
    perceptual_range: float = PerceptionParams.perceptual_range

    def __post_init__(self) -> None:
        check_ranges(self, PARAMETER_RANGES)

    @property
    def perception(self) -> PerceptionParams:
        return PerceptionParams(**{f.name: getattr(self, f.name)
                                   for f in fields(PerceptionParams)})


class MapLearner:
    """Learn a map of occupied space from a stream of ``Step``s with (PA)FARTNA: a
    :class:`~pafart_tools.models.MapModel`. ``removal=False`` is FARTNA (no Section V)."""

    def __init__(self, bounds, params: LearnerParams | None = None, *, removal: bool = True,
                 laser_mount: Pose2D = Pose2D(0.0, 0.0, 0.0),  # noqa: B008 - immutable
                 ir_mount: Pose2D = Pose2D(0.0, 0.0, 0.0)) -> None:  # noqa: B008
        self.removal = removal
        self.params = params or LearnerParams()
        self.bounds = tuple(float(v) for v in bounds)
        self.laser_mount = laser_mount
        self.ir_mount = ir_mount
        self.scaling = Scaling(self.bounds, self.params.margin)
        self.points_learned = 0
        self.points_dropped = 0
        self.scans = 0
        self._perception = self.params.perception
        self.perceptual_range = self.params.perceptual_range
        self.net = PAFARTNA(dim=2, rho=self.vigilance, alpha=self.params.alpha)
        self.far_ids: list[int] = []
        self._next_id = 0
        # The FARs' world boxes in category order, rows 0..N−1 of a buffer kept in step with
        # the network: learning and the CD operations rewrite only the rows they change, so a
        # scan costs what it changes, not the size of the map.
        self._boxes = np.empty((64, 4))

    @property
    def vigilance(self) -> float:
        """rho from (5): |R| <= (1 − rho)·M, with max_far_size metres = |R| in FART units."""
        if self.params.rho >= 0:
            return self.params.rho
        return max(0.0, 1.0 - self.scaling.size_to_unit(self.params.max_far_size) / 2)

    @property
    def n_categories(self) -> int:
        return self.net.n_categories

    def rects(self) -> np.ndarray:
        """(N, 4) world boxes of the FARs, in category order: a copy, which later learning
        leaves as it is."""
        return self._boxes[: self.net.n_categories].copy()

    def _set_boxes(self, rows: np.ndarray) -> None:
        """Recompute the world boxes of categories ``rows`` (growing the buffer for new ones)."""
        n = self.net.n_categories
        if n > len(self._boxes):
            grown = np.empty((max(n, 2 * len(self._boxes)), 4))
            grown[: len(self._boxes)] = self._boxes
            self._boxes = grown
        s = self.scaling
        _world_boxes_at(self.net.weights, rows, s.origin[0], s.origin[1], s.scale, self._boxes)

    @property
    def model_bytes(self) -> int:
        """Memory the map needs: 4 float64 per FAR."""
        return self.net.n_categories * 4 * 8

    # ---- learning ----------------------------------------------------------------------------

    def update(self, step: Step, pose: Pose2D) -> list[MapEvent]:
        """One step: perceive removals with the laser, then learn the laser and IR points."""
        self.scans += 1
        events: list[MapEvent] = []
        laser = sensor_pose(pose, self.laser_mount)
        if self.removal and step.laser is not None:
            events += self._perceive_removals(step, laser)
        points = self._points(step, pose, laser)
        if len(points):
            events += self._learn(points)
        return events

    def _points(self, step: Step, pose: Pose2D, laser: Pose2D) -> np.ndarray:
        """The step's laser and IR points in FART space; points outside it are counted."""
        perception, origin, scale = self._perception, self.scaling.origin, self.scaling.scale
        parts = []
        if step.laser is not None:
            parts.append(scan_points_unit(step.laser, laser, perception, origin, scale))
        if step.ir is not None and self.params.use_ir:
            parts.append(scan_points_unit(step.ir, sensor_pose(pose, self.ir_mount), perception,
                                          origin, scale))
        for _, dropped in parts:
            self.points_dropped += dropped
        if len(parts) == 1:
            return parts[0][0]
        return np.concatenate([p for p, _ in parts]) if parts else np.empty((0, 2))

    def _learn(self, unit_points: np.ndarray) -> list[MapEvent]:
        net = self.net
        n_before = net.n_categories
        changed = np.zeros(n_before + len(unit_points), dtype=bool)
        net.learn_many(unit_points, check=False, changed=changed)
        self.points_learned += len(unit_points)
        touched = np.flatnonzero(changed[:n_before])
        self._set_boxes(np.concatenate([touched, np.arange(n_before, net.n_categories)]))
        boxes = self._boxes
        events = []
        for rect in boxes[n_before:net.n_categories].tolist():
            events.append(MapEvent("created", self._next_id, tuple(rect)))
            self.far_ids.append(self._next_id)
            self._next_id += 1
        if len(touched):
            ids = self.far_ids
            events += [MapEvent("grown", ids[j], tuple(rect))
                       for j, rect in zip(touched.tolist(), boxes[touched].tolist(), strict=True)]
        return events

    def _perceive_removals(self, step: Step, laser: Pose2D) -> list[MapEvent]:
        n = self.net.n_categories
        if n == 0:
            return []
        decisions = removal_decisions(self._boxes[:n], step.laser, laser, self._perception)
        before = {d.index: tuple(self._boxes[d.index].tolist()) for d in decisions}
        events: list[MapEvent] = []
        # Highest index first, so that eq. (6) only ever moves categories already decided.
        for d in sorted(decisions, key=lambda d: -d.index):
            far_id = self.far_ids[d.index]
            box = before[d.index]
            if d.action == PRUNE:
                self._prune(d.index)
                events.append(MapEvent("pruned", far_id, box, (box,)))
                continue
            lo, hi = self.scaling.rect_to_unit(d.keep)
            self.net.direct_update(d.index, lo, hi)
            self._set_boxes(np.array([d.index]))
            remains = [d.keep] if d.new is None else [d.keep, d.new]
            events.append(MapEvent("shrunk", far_id, tuple(d.keep),
                                   tuple(box_minus(box, remains))))
            if d.action == SPLIT:
                lo, hi = self.scaling.rect_to_unit(d.new)
                self._set_boxes(np.array([self.net.direct_create(lo, hi)]))
                self.far_ids.append(self._next_id)
                events.append(MapEvent("split", self._next_id, tuple(d.new)))
                self._next_id += 1
        return events

    def _prune(self, j: int) -> None:
        last = self.net.n_categories - 1
        self.net.prune(j, preserve_order=self.params.preserve_order)
        if self.params.preserve_order:  # eq. (8): the categories after j move down one
            self._boxes[j:last] = self._boxes[j + 1:last + 1]
            del self.far_ids[j]
        else:  # eq. (6): the last category takes j's place
            self._boxes[j] = self._boxes[last]
            self.far_ids[j] = self.far_ids[-1]
            self.far_ids.pop()


@njit(cache=True)
def _world_boxes_at(w, rows, ox, oy, scale, out):
    """World boxes (x0, y0, x1, y1) of the complement-coded 2-D categories ``rows``, into the
    same rows of ``out``: the numbers of ``Scaling.rects_to_world(PAFARTNA.rectangles())``,
    v = max(1 − v^c, u)."""
    for j in rows:
        u0, u1 = w[j, 0], w[j, 1]
        v0, v1 = max(1.0 - w[j, 2], u0), max(1.0 - w[j, 3], u1)
        out[j, 0], out[j, 1] = u0 / scale + ox, u1 / scale + oy
        out[j, 2], out[j, 3] = v0 / scale + ox, v1 / scale + oy


def pafartna(bounds, settings: Mapping[str, Any], laser_mount: Pose2D) -> MapLearner:
    """PAFARTNA: FARTNA learning with the removal perception of Section V (prunes, shrinks)."""
    return MapLearner(bounds, apply_settings(LearnerParams(), settings), laser_mount=laser_mount)


def fartna(bounds, settings: Mapping[str, Any], laser_mount: Pose2D) -> MapLearner:
    """FARTNA (1999): the same learner without removal perception; nothing is forgotten."""
    return MapLearner(bounds, apply_settings(LearnerParams(), settings), removal=False,
                      laser_mount=laser_mount)


pafartna.parameters = fartna.parameters = {f.name: f.default for f in fields(LearnerParams)}
pafartna.ranges = fartna.ranges = {name: text for name, (_, _, text) in PARAMETER_RANGES.items()}
