"""Records shared across the toolkit: plain, immutable, numpy-friendly."""

from __future__ import annotations

from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np

__all__ = ["Event", "PartitionCells", "Plan", "Pose2D", "Scan", "Step", "StepBatch", "WorldUpdate"]


class Pose2D(NamedTuple):
    """Planar pose: metres and radians."""

    x: float
    y: float
    theta: float


class Scan(NamedTuple):
    """One planar range scan in its sensor frame; no-return beams are ``inf``. Intensities
    (one per beam, or None) and ``scan_time`` (s) travel with a real scan; nothing uses them."""

    stamp_ns: int
    ranges_m: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    frame_id: str
    intensities: np.ndarray | None = None
    scan_time: float = 0.0

    @property
    def angles_rad(self) -> np.ndarray:
        """Beam angles in the sensor frame (read-only: shared by scans of one geometry)."""
        return _beam_angles(self.angle_min, self.angle_increment, len(self.ranges_m))

    def counter_clockwise(self) -> Scan:
        """The same beams in order of increasing angle. Many real lidars publish clockwise
        scans (``angle_increment < 0``); code that walks beams by angle takes this view."""
        if self.angle_increment >= 0:
            return self
        last = self.angle_min + self.angle_increment * (len(self.ranges_m) - 1)
        return self._replace(ranges_m=self.ranges_m[::-1], angle_min=last,
                             angle_increment=-self.angle_increment,
                             intensities=None if self.intensities is None
                             else self.intensities[::-1])


class Step(NamedTuple):
    """Everything the robot sensed at one time stamp."""

    stamp_ns: int
    laser: Scan | None
    ir: Scan | None
    odom: Pose2D | None
    truth: Pose2D | None


class WorldUpdate(NamedTuple):
    """Ground truth: obstacles added (id -> (x0, y0, x1, y1)) and removed at ``stamp_ns``."""

    stamp_ns: int
    added: dict[str, tuple[float, float, float, float]]
    removed: tuple[str, ...]


class Event(NamedTuple):
    """A `/pafart/events` record: trial_start, trial_end, world_change, stuck, ..."""

    stamp_ns: int
    kind: str
    data: dict[str, Any]


class StepBatch(NamedTuple):
    """Consecutive steps as arrays: the simulator's bulk output, cheap to write.

    ``truth`` and ``odom`` are (n, 3) x, y, theta; ``laser`` and ``ir`` are (n, beams) ranges,
    ``ir`` with zero columns when there is no IR ring. ``laser_template``/``ir_template`` hold
    the per-scan constants (angles, limits, frame) with empty ranges.
    """

    stamps_ns: np.ndarray
    truth: np.ndarray | None
    odom: np.ndarray
    laser: np.ndarray
    ir: np.ndarray
    laser_template: Scan
    ir_template: Scan | None

    def steps(self) -> list[Step]:
        lt, it = self.laser_template, self.ir_template
        out = []
        for k in range(len(self.stamps_ns)):
            stamp = int(self.stamps_ns[k])
            out.append(Step(
                stamp,
                lt._replace(stamp_ns=stamp, ranges_m=self.laser[k]),
                it._replace(stamp_ns=stamp, ranges_m=self.ir[k]) if it is not None else None,
                Pose2D(*self.odom[k].tolist()),
                Pose2D(*self.truth[k].tolist()) if self.truth is not None else None,
            ))
        return out


class Plan(NamedTuple):
    """Goal mode: the path POTF predicted before a real aim, (n, 2) world points."""

    stamp_ns: int
    path: np.ndarray


class PartitionCells(NamedTuple):
    """Goal mode: the parti-game cells, (n, 4) boxes, whenever they changed."""

    stamp_ns: int
    cells: np.ndarray


@lru_cache(maxsize=16)
def _beam_angles(angle_min: float, angle_increment: float, n: int) -> np.ndarray:
    angles = angle_min + angle_increment * np.arange(n)
    angles.flags.writeable = False
    return angles

