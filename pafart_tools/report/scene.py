"""What a report draws, per trial: the true world, the FARs at trial end, the sensor points and
the robot's path. The world, points and path come from the bundle's log; the FARs from the
bundle's map.mcap snapshot at the trial's end."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..bundle import Bundle, BundleError, find_log
from ..logio import open_log
from ..mapfile import read_snapshots
from ..perception import sensor_pose
from ..types import Event, PartitionCells, Plan, Pose2D, Step, WorldUpdate

__all__ = ["TrialScene", "load_scenes"]

_MAX_POINTS = 20_000


@dataclass
class TrialScene:
    trial: int
    t_start: float
    t_end: float
    start: tuple[float, float, float] | None
    goal: tuple[float, float, float, float] | None
    present: dict[str, tuple] = field(default_factory=dict)
    removed: dict[str, tuple] = field(default_factory=dict)
    path: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    points: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    fars: np.ndarray = field(default_factory=lambda: np.empty((0, 4)))
    end_ns: int = 0
    plans: list[np.ndarray] = field(default_factory=list)  # goal mode: POTF paths
    cells: np.ndarray = field(default_factory=lambda: np.empty((0, 4)))  # partition at the end


def load_scenes(bundle: Bundle, logs: Sequence[str | Path] = ()) -> list[TrialScene]:
    """One scene per trial of the bundle's log (the whole log as one scene without trials);
    ``logs``: where else the log may be (``find_log``)."""
    pose_kind = bundle.info.get("pose", "odom")
    scenes: list[TrialScene] = []
    present: dict[str, tuple] = {}
    removed: dict[str, tuple] = {}
    current: TrialScene | None = None
    path: list[tuple[float, float]] = []
    points: list[np.ndarray] = []

    def close(stamp_ns: int) -> None:
        nonlocal path, points
        if current is None:
            return
        current.t_end = stamp_ns / 1e9
        current.present, current.removed = dict(present), dict(removed)
        current.path = np.array(path).reshape(-1, 2)
        pts = np.concatenate(points) if points else np.empty((0, 2))
        step = max(1, len(pts) // _MAX_POINTS)
        current.points = pts[::step]
        current.end_ns = stamp_ns
        scenes.append(current)
        path, points = [], []

    with open_log(find_log(bundle, logs)) as log:
        mount = Pose2D(*(log.metadata.get("laser") or {}).get("mount", (0.0, 0.0, 0.0)))
        last = 0
        for record in log.records():
            last = record.stamp_ns
            if isinstance(record, WorldUpdate):
                for oid in record.removed:
                    if oid in present:
                        removed[oid] = present.pop(oid)
                present.update(record.added)
                for oid in record.added:
                    removed.pop(oid, None)
            elif isinstance(record, Event):
                if record.kind == "trial_start":
                    close(record.stamp_ns)
                    removed = {}
                    d = record.data
                    current = TrialScene(int(d.get("trial", len(scenes))), record.stamp_ns / 1e9,
                                         record.stamp_ns / 1e9,
                                         tuple(d["start"]) if d.get("start") else None,
                                         tuple(d["goal"]) if d.get("goal") else None)
                elif record.kind == "trial_end":
                    close(record.stamp_ns)
                    current = None
            elif isinstance(record, Plan):
                if current is not None:
                    current.plans.append(record.path)
            elif isinstance(record, PartitionCells):
                if current is not None:
                    current.cells = record.cells
            elif isinstance(record, Step):
                if current is None:
                    current = TrialScene(len(scenes), record.stamp_ns / 1e9,
                                         record.stamp_ns / 1e9, None, None)
                robot = (record.truth if pose_kind == "truth" else record.odom) or \
                    record.odom or record.truth
                if robot is None:
                    continue
                path.append((robot.x, robot.y))
                for scan, where in ((record.laser, sensor_pose(robot, mount)),
                                    (record.ir, robot)):
                    if scan is None:
                        continue
                    ok = np.isfinite(scan.ranges_m) & (scan.ranges_m <= scan.range_max)
                    a = where.theta + scan.angles_rad[ok]
                    r = scan.ranges_m[ok]
                    points.append(np.stack([where.x + r * np.cos(a), where.y + r * np.sin(a)],
                                           1))
        close(last)
    snapshots = {}
    if (bundle.path / "map.mcap").exists() and scenes:
        snapshots = read_snapshots(bundle.path / "map.mcap", [s.end_ns for s in scenes],
                                   BundleError)
    for scene in scenes:
        if scene.end_ns in snapshots:
            scene.fars = snapshots[scene.end_ns]
    return scenes
