"""Exports into the formats other tools read: the learned map for nav2's map_server (YAML + PGM),
its boxes as CSV or GeoJSON, and a log's trajectory for evo (TUM, KITTI)."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .atomic import write_text_atomic
from .bundle import BundleError, read_bundle
from .errors import ConfigError, LogError
from .logio import open_log
from .mapfile import read_occupancy, snapshot_at
from .occupancy import map_server_yaml, pgm

__all__ = ["MAP_FORMATS", "TRAJECTORY_FORMATS", "MapExport", "export_map", "export_trajectory"]

MAP_FORMATS = (".yaml", ".yml", ".csv", ".geojson")
TRAJECTORY_FORMATS = (".tum", ".kitti")


@dataclass(frozen=True)
class MapExport:
    files: list[Path]
    stamp_s: float  # the snapshot's log time
    boxes: int
    shape: tuple[int, int] | None = None  # (height, width) cells of a map_server export


def _suffix(path: Path, allowed: tuple[str, ...], what: str) -> str:
    suffix = path.suffix.lower()
    if suffix not in allowed:
        raise ConfigError(f"{path}: {what} is written as {', '.join(allowed)}")
    if path.is_dir():
        raise ConfigError(f"{path}: is a directory; give a file name")
    return suffix


def _write(path: Path, content: str | bytes) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write here: {exc.strerror or exc}") from None
    write_text_atomic(path, content)


_MAX_AT_S = 1.8e10  # 2^64 ns; a ROS log stamped in Unix time is at ~1.7e9 s


def _at_ns(at: float | None) -> int | None:
    if at is None:
        return None
    if not (math.isfinite(at) and 0 <= at <= _MAX_AT_S):
        raise ConfigError(f"--at must be a log time in seconds in [0, {_MAX_AT_S:g}] "
                          f"(MCAP's 64-bit nanoseconds), got {at}")
    return round(at * 1e9)


def export_map(bundle: str | Path, output: str | Path, at: float | None = None) -> MapExport:
    """The bundle's map at log time ``at`` seconds (the last snapshot at or before it; default
    the last one) into ``output``: ``.yaml`` writes nav2 map_server's pair (the YAML and a PGM
    of the same stem beside it, from map.mcap's OccupancyGrid); ``.csv`` and ``.geojson``
    the boxes with their ids (the category index at that snapshot)."""
    output = Path(output)
    suffix = _suffix(output, MAP_FORMATS, "a map")
    at_ns = _at_ns(at)
    b = read_bundle(bundle)
    mapfile = b.path / "map.mcap"
    if not mapfile.is_file():
        raise BundleError(f"{b.path}: has no map.mcap")
    if suffix in (".yaml", ".yml"):
        found = read_occupancy(mapfile, at_ns, BundleError)
        if found is None:
            raise BundleError(f"{mapfile}: holds no OccupancyGrid (/map); replay the log "
                              "again without --grid-resolution 0")
        stamp, geometry, grid = found
        image = output.with_suffix(".pgm")
        _write(image, pgm(grid))
        _write(output, map_server_yaml(image, geometry))
        snapshot = snapshot_at(mapfile, stamp, BundleError)
        return MapExport([output, image], stamp / 1e9, 0 if snapshot is None else
                         len(snapshot[1]), grid.shape)
    snapshot = snapshot_at(mapfile, at_ns, BundleError)
    if snapshot is None:
        raise BundleError(f"{mapfile}: holds no map snapshots")
    stamp, rects = snapshot
    text = _boxes_csv(rects) if suffix == ".csv" else _boxes_geojson(rects, stamp)
    _write(output, text)
    return MapExport([output], stamp / 1e9, len(rects))


def _boxes_csv(rects: np.ndarray) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["id", "x0", "y0", "x1", "y1"])
    for k, (x0, y0, x1, y1) in enumerate(rects.tolist()):
        writer.writerow([k, repr(x0), repr(y0), repr(x1), repr(y1)])
    return buffer.getvalue()


def _boxes_geojson(rects: np.ndarray, stamp_ns: int) -> str:
    """A FeatureCollection of box polygons in the map frame (metres, not longitude and
    latitude: GeoJSON tools that assume WGS 84 show them at the null island)."""
    features = [{"type": "Feature", "id": k, "properties": {"id": k},
                 "geometry": {"type": "Polygon", "coordinates": [[
                     [x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]]}}
                for k, (x0, y0, x1, y1) in enumerate(rects.tolist())]
    return json.dumps({"type": "FeatureCollection", "name": "pafart map boxes",
                       "properties": {"frame": "map", "units": "m", "t": stamp_ns / 1e9},
                       "features": features}, indent=1) + "\n"


def export_trajectory(log: str | Path, output: str | Path, source: str = "odom",
                      progress: Callable[[float], None] | None = None) -> int:
    """The robot's poses (``source`` odom or truth) as a TUM file (``t x y z qx qy qz qw``,
    one pose per step) or a KITTI file (a 3 × 4 pose matrix per line, no times); returns the
    number of poses. evo reads both (``evo_ape tum truth.tum odom.tum``)."""
    output = Path(output)
    suffix = _suffix(output, TRAJECTORY_FORMATS, "a trajectory")
    if source not in ("odom", "truth"):
        raise ConfigError(f"--source must be odom or truth, got {source!r}")
    role = {"odom": "odom", "truth": "truth_pose"}[source]
    lines = []
    with open_log(log) as reader:
        start, end = reader.time_range_ns()
        for step in reader.records(roles={role}):
            pose = step.odom if source == "odom" else step.truth
            if pose is None:
                continue
            sec, nsec = divmod(step.stamp_ns, 1_000_000_000)
            c, s = math.cos(pose.theta), math.sin(pose.theta)
            if suffix == ".tum":
                lines.append(f"{sec}.{nsec:09d} {pose.x!r} {pose.y!r} 0.0 0.0 0.0 "
                             f"{math.sin(pose.theta / 2)!r} {math.cos(pose.theta / 2)!r}")
            else:
                lines.append(f"{c!r} {-s!r} 0.0 {pose.x!r} {s!r} {c!r} 0.0 {pose.y!r} "
                             "0.0 0.0 1.0 0.0")
            if progress is not None and len(lines) % 1000 == 0:
                progress((step.stamp_ns - start) / max(end - start, 1))
    if not lines:
        hint = " (a real log has no ground truth: use --source odom)" if source == "truth" \
            else ""
        raise LogError(f"{log}: has no {source} poses{hint}")
    _write(output, "\n".join(lines) + "\n")
    return len(lines)
