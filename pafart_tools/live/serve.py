"""`replay --serve`: a replay shown in Foxglove while it learns.

A foxglove-sdk WebSocket server (``ws://localhost:8765`` by default) serves, paced at ``rate``
× the log's own time (0: as fast as the replay goes):

- every scan: ``/scan`` (sensor_msgs/LaserScan, as in the log) and ``/tf`` (``map → base``,
  ``base → laser``);
- every evaluation: ``/map/fars`` (visualization_msgs/MarkerArray: DELETEALL, then one CUBE
  per FAR, id = its row), ``/map`` (nav_msgs/OccupancyGrid, as map.mcap's, when there is a
  grid), ``/path`` (nav_msgs/Path: the poses replayed so far) and ``/map/metrics`` (JSON, the
  evaluation row; its prediction metrics come a scan later, so they are null here).

Nothing is encoded for a topic no client subscribes to. The bundle is the same as without.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np

from ..bundle import json_safe
from ..errors import ConfigError
from ..logio import codecs
from ..logio.contract import Frames
from ..occupancy import GridGeometry
from ..types import Pose2D, Step
from .bridge import LASER_SCAN
from .server import Server

__all__ = ["LiveView"]

_FAR_COLOUR = (0.85, 0.2, 0.2, 0.6)
_FAR_HEIGHT = 0.3
_PATH_POSES = 2000  # at most; the path is thinned by half when it would grow past


class LiveView:
    """``replay(log, out, live=LiveView(port=8765, rate=1.0))``; ``port=0`` takes a free one
    (``view.url`` says which)."""

    def __init__(self, port: int = 8765, rate: float = 1.0, host: str = "127.0.0.1") -> None:
        if not (isinstance(rate, int | float) and math.isfinite(rate) and 0 <= rate <= 1e6):
            raise ConfigError(f"--rate must lie in [0, 1e6] (0: as fast as possible), got {rate}")
        self.rate = float(rate)
        self.server = Server(port, host)
        s = self.server
        self._scan = s.channel("/scan", LASER_SCAN)
        self._tf = s.channel("/tf", "tf2_msgs/msg/TFMessage")
        self._fars = s.channel("/map/fars", "visualization_msgs/msg/MarkerArray")
        self._grid = s.channel("/map", "nav_msgs/msg/OccupancyGrid")
        self._path = s.channel("/path", "nav_msgs/msg/Path")
        self._metrics = s.json_channel("/map/metrics", {"title": "pafart.Evaluation",
                                                        "type": "object"})
        self.frames = Frames()
        self.mount = Pose2D(0.0, 0.0, 0.0)
        self._start: tuple[int, float] | None = None  # first stamp, its wall time
        self._path_every = 1  # keep every k-th pose
        self._poses: list[tuple[int, Pose2D]] = []
        self._seen = 0

    @property
    def url(self) -> str:
        return self.server.url

    def begin(self, frames: Frames, mount: Pose2D) -> None:
        """The log's frame names and laser mount, before its first scan."""
        self.frames, self.mount = frames, mount

    def _pace(self, stamp_ns: int) -> None:
        if self._start is None:
            self._start = (stamp_ns, time.monotonic())
            return
        if self.rate > 0:
            first, wall = self._start
            wait = wall + (stamp_ns - first) / 1e9 / self.rate - time.monotonic()
            if wait > 0:
                time.sleep(wait)

    def scan(self, step: Step, robot: Pose2D) -> None:
        """A scan just learned, with the pose the map learned it at."""
        self._pace(step.stamp_ns)
        t, f = step.stamp_ns, self.frames
        if self._seen % self._path_every == 0:
            self._poses.append((t, robot))
            if len(self._poses) > _PATH_POSES:
                self._poses = self._poses[::2]
                self._path_every *= 2
        self._seen += 1
        if self._scan.has_sinks():
            self._scan.log(codecs.encode_laser_scan(step.laser), log_time=t)
        if self._tf.has_sinks():
            laser = step.laser.frame_id or f.laser
            self._tf.log(codecs.encode_tf(t, [(f.map, f.base, robot), (f.base, laser,
                                                                      self.mount)]), log_time=t)

    def snapshot(self, stamp_ns: int, rects: np.ndarray,
                 occupancy: tuple[GridGeometry, np.ndarray] | None, row: dict) -> None:
        """An evaluation: the map, its grid, the path so far and the metrics row."""
        f = self.frames
        if self._fars.has_sinks():
            self._fars.log(codecs.encode_cube_markers(stamp_ns, f.map, "fars", rects,
                                                      _FAR_COLOUR, _FAR_HEIGHT), log_time=stamp_ns)
        if occupancy is not None and self._grid.has_sinks():
            g, grid = occupancy
            self._grid.log(codecs.encode_occupancy_grid(stamp_ns, f.map, g.resolution,
                                                        (g.x0, g.y0), grid), log_time=stamp_ns)
        if self._path.has_sinks():
            stamps = [t for t, _ in self._poses]
            self._path.log(codecs.encode_path(stamp_ns, f.map, stamps, [p for _, p in
                                                                        self._poses]),
                           log_time=stamp_ns)
        if self._metrics.has_sinks():
            self._metrics.log(json.dumps(json_safe(row)).encode(), log_time=stamp_ns)

    def close(self) -> None:
        self.server.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

