"""``map.mcap``: the learned map over time, written by ``replay`` and read by the report.

One snapshot per evaluation: the whole map as one ``visualization_msgs/MarkerArray`` with a
single TRIANGLE_LIST marker on ``/map/fars`` (frame ``map``), two triangles per box in the
vertex order of ``codecs.box_triangles``, so Foxglove draws it as it is; and the same map as a
``nav_msgs/OccupancyGrid`` on ``/map`` (``occupancy``), which nav2 and RViz read. This module
is the only one that knows those encodings; read them back with :func:`read_snapshots` and
:func:`read_occupancy`.

    from pafart_tools.mapfile import read_snapshots
    for stamp_ns, boxes in read_snapshots("exp2-pafartna/map.mcap").items(): ...
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .bundle import json_safe
from .errors import LogError
from .inputs import regular_file
from .logio import LogWriter
from .logio import codecs as cdr
from .occupancy import GridGeometry

__all__ = ["GRID_TOPIC", "MAP_TOPIC", "METRICS_TOPIC", "MapWriter", "read_occupancy",
           "read_snapshots", "snapshot_at"]

MAP_TOPIC = "/map/fars"
GRID_TOPIC = "/map"
METRICS_TOPIC = "/map/metrics"  # JSON, one message per evaluation: Foxglove plots them
_TYPE = "visualization_msgs/msg/MarkerArray"
_GRID_TYPE = "nav_msgs/msg/OccupancyGrid"
_COLOUR = (0.85, 0.2, 0.2, 0.6)
_Z = 0.01  # a hair above the floor, so the map draws over a grid at z = 0


class MapWriter:
    """Write snapshots into ``path`` (a partial file until ``close``; ``abort`` removes it)."""

    def __init__(self, path: str | Path) -> None:
        # zstd: a snapshot of the whole map repeats the last one's boxes and cells, and zstd
        # takes 3× fewer bytes than lz4 for it (an Intel-lab grid: 12 against 36 KB) in 1 ms
        self.writer = LogWriter(Path(path), {"source": "replay"}, compression="zstd").open()
        self._metrics_channel: int | None = None
        self._stamps: list[int] = []  # of the snapshots, for the metrics written at the end

    def snapshot(self, stamp_ns: int, rects: np.ndarray,
                 occupancy: tuple[GridGeometry, np.ndarray] | None = None) -> None:
        """The map's (N, 4) boxes x0, y0, x1, y1 at ``stamp_ns``, and its occupancy grid."""
        self._stamps.append(stamp_ns)
        self.writer.write_raw(MAP_TOPIC, _TYPE, stamp_ns, cdr.encode_triangle_marker(
            stamp_ns, "map", "fars", 0, cdr.box_triangles(rects, _Z), _COLOUR))
        if occupancy is not None:
            g, grid = occupancy
            self.writer.write_raw(GRID_TOPIC, _GRID_TYPE, stamp_ns, cdr.encode_occupancy_grid(
                stamp_ns, "map", g.resolution, (g.x0, g.y0), grid))

    def metrics(self, rows: list[dict]) -> None:
        """The evaluation rows (``t`` in seconds, metric values), one per snapshot in order, as
        JSON messages with a JSON schema at their snapshots' stamps; a missing value is null."""
        if len(rows) != len(self._stamps):
            raise ValueError(f"{len(rows)} metric rows for {len(self._stamps)} snapshots")
        writer = self.writer.mcap_writer
        if self._metrics_channel is None:
            fields = sorted({k for row in rows for k, v in row.items()
                             if isinstance(v, int | float) and not isinstance(v, bool)})
            schema = {"type": "object", "title": "pafart evaluation", "properties": {
                k: {"type": ["number", "null"]} for k in fields} | {"event": {"type": "string"}}}
            sid = writer.register_schema("pafart.Evaluation", "jsonschema",
                                         json.dumps(schema).encode())
            self._metrics_channel = writer.register_channel(METRICS_TOPIC, "json", sid)
        for k, (stamp, row) in enumerate(zip(self._stamps, rows, strict=True)):
            writer.add_message(self._metrics_channel, stamp, json.dumps(json_safe(row)).encode(),
                               stamp, k)

    def close(self) -> None:
        self.writer.close()

    def abort(self) -> None:
        self.writer.abort()


@contextmanager
def _reading(path: Path, what: str, error: type[Exception]) -> Iterator[None]:
    """mcap and the decoders raise many kinds on damaged input: one ``error`` line for all."""
    try:
        yield
    except error:
        raise
    except Exception as exc:
        raise error(f"{path}: damaged {what} ({type(exc).__name__}: {str(exc)[:80]}); replay "
                    "the log again") from None


def _last_at(path: Path, topic: str, at_ns: int | None, error: type[Exception]
             ) -> tuple[int, bytes] | None:
    """The last message on ``topic`` at or before ``at_ns`` (else the first), read backwards
    through the index: only the chunks that hold it are decompressed."""
    from mcap.reader import make_reader

    with open(regular_file(path, error), "rb") as f:
        reader = make_reader(f)
        end = None if at_ns is None else at_ns + 1  # end_time is exclusive
        for _, _, message in reader.iter_messages(topics=[topic], end_time=end, reverse=True):
            return message.log_time, bytes(message.data)
        for _, _, message in reader.iter_messages(topics=[topic]):
            return message.log_time, bytes(message.data)
    return None


def snapshot_at(path: str | Path, at_ns: int | None = None, error: type[Exception] = LogError
                ) -> tuple[int, np.ndarray] | None:
    """The boxes of the snapshot at ``at_ns`` (the last at or before it, else the first;
    default the last of all) and its stamp; None when the file holds none."""
    path = Path(path)
    with _reading(path, "map snapshots", error):
        found = _last_at(path, MAP_TOPIC, at_ns, error)
        if found is None:
            return None
        return found[0], cdr.triangle_boxes(cdr.decode_triangle_points(found[1]))


def read_occupancy(path: str | Path, at_ns: int | None = None,
                   error: type[Exception] = LogError
                   ) -> tuple[int, GridGeometry, np.ndarray] | None:
    """The occupancy grid at ``at_ns`` (the last one at or before it, else the first; default
    the last of all): its stamp, geometry and (height, width) int8 cells; None when the file
    holds none (replayed without one)."""
    path = Path(path)
    with _reading(path, "occupancy grid", error):
        found = _last_at(path, GRID_TOPIC, at_ns, error)
        if found is None:
            return None
        resolution, (x0, y0), grid = cdr.decode_occupancy_grid(found[1])
        resolution = float(f"{resolution:.7g}")  # the message's float32, as it was given
        return found[0], GridGeometry(x0, y0, resolution, grid.shape[1], grid.shape[0]), grid


def read_snapshots(path: str | Path, stamps: Iterable[int] | None = None,
                   error: type[Exception] = LogError) -> dict[int, np.ndarray]:
    """The snapshots' (N, 4) boxes by stamp: every one, or for each of ``stamps`` the last one
    at or before it (else the first), decoding only those. A damaged file raises ``error``
    with one line naming it."""
    from mcap.reader import make_reader

    path = Path(path)
    wanted = None if stamps is None else sorted(set(stamps))
    chosen: dict[int, tuple[int, bytes]] = {}
    with _reading(path, "map snapshots", error), open(regular_file(path, error), "rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=[MAP_TOPIC]):
            t = message.log_time
            if wanted is None:
                chosen[t] = (t, message.data)
                continue
            for stamp in wanted:
                best = chosen.get(stamp)
                if best is None or best[0] <= t <= stamp:
                    chosen[stamp] = (t, message.data)
        return {stamp: cdr.triangle_boxes(cdr.decode_triangle_points(data))
                for stamp, (_, data) in chosen.items()}
