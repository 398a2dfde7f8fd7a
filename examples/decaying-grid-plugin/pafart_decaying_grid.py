"""A map model from outside pafart-tools: an occupancy grid whose evidence decays.

Every scan, each cell's evidence is multiplied by ``decay``; a return adds one to the cell it
ends in. A cell is occupied while its evidence is at least ``threshold``: an object that
stops being seen fades from the map after about log(threshold) / log(decay) scans, whatever
the laser shows in front of it (no ray tracing: the simplest forgetting there is).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from pafart_tools.models import MapEvent
from pafart_tools.perception import sensor_pose
from pafart_tools.types import Pose2D, Step

DEFAULTS = {"resolution": 0.1, "decay": 0.98, "threshold": 0.5}


class DecayingGrid:
    def __init__(self, bounds, resolution: float, decay: float, threshold: float,
                 laser_mount: Pose2D) -> None:
        self.x0, self.y0, x1, y1 = bounds
        self.resolution, self.decay, self.threshold = resolution, decay, threshold
        self.laser_mount = laser_mount
        self.evidence = np.zeros((math.ceil((x1 - self.x0) / resolution),
                                  math.ceil((y1 - self.y0) / resolution)))
        self.params = {"resolution": resolution, "decay": decay, "threshold": threshold}

    @property
    def n_categories(self) -> int:
        return int((self.evidence >= self.threshold).sum())

    @property
    def model_bytes(self) -> int:
        return self.evidence.nbytes

    def update(self, step: Step, pose: Pose2D) -> list[MapEvent]:
        self.evidence *= self.decay
        if step.laser is None:
            return []
        laser = sensor_pose(pose, self.laser_mount)
        scan = step.laser
        hit = np.isfinite(scan.ranges_m) & (scan.ranges_m <= scan.range_max)
        angles = laser.theta + scan.angles_rad[hit]
        x = laser.x + scan.ranges_m[hit] * np.cos(angles)
        y = laser.y + scan.ranges_m[hit] * np.sin(angles)
        i = np.floor((x - self.x0) / self.resolution).astype(int)
        j = np.floor((y - self.y0) / self.resolution).astype(int)
        inside = (i >= 0) & (i < self.evidence.shape[0]) & (j >= 0) & (j < self.evidence.shape[1])
        np.add.at(self.evidence, (i[inside], j[inside]), 1.0)
        return []  # no FAR ids here: nothing for planning to forget region by region

    def rects(self) -> np.ndarray:
        i, j = np.nonzero(self.evidence >= self.threshold)
        r = self.resolution
        return np.column_stack([self.x0 + i * r, self.y0 + j * r,
                                self.x0 + (i + 1) * r, self.y0 + (j + 1) * r]).reshape(-1, 4)


def decaying_grid(bounds, settings: Mapping[str, Any], laser_mount: Pose2D) -> DecayingGrid:
    """Occupancy grid whose evidence decays every scan (an example plugin)."""
    values = {**DEFAULTS, **{k: float(v) for k, v in settings.items()}}
    if not 0.005 <= values["resolution"] <= 10:
        raise ValueError(f"resolution = {values['resolution']} m: must lie in [0.005, 10]")
    if not 0 < values["decay"] <= 1:
        raise ValueError(f"decay = {values['decay']}: must lie in (0, 1]")
    return DecayingGrid(bounds, values["resolution"], values["decay"], values["threshold"],
                        laser_mount)


decaying_grid.parameters = DEFAULTS  # unknown --set names are refused with these listed
