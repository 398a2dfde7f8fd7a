"""``map.mcap``: the learned map over time, written by ``replay`` and read by the report.

One snapshot per evaluation: the whole map as one ``visualization_msgs/MarkerArray`` with a
single TRIANGLE_LIST marker on ``/map/fars`` (frame ``map``), two triangles per box in the
vertex order of ``codecs.box_triangles``, so Foxglove draws it as it is. This module is the
only one that knows that encoding; read snapshots back with :func:`read_snapshots`.

    from pafart_tools.mapfile import read_snapshots
    for stamp_ns, boxes in read_snapshots("exp2-pafartna/map.mcap").items(): ...
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from .errors import LogError
from .inputs import regular_file
from .logio import LogWriter
from .logio import codecs as cdr

__all__ = ["MAP_TOPIC", "MapWriter", "read_snapshots"]

MAP_TOPIC = "/map/fars"
_TYPE = "visualization_msgs/msg/MarkerArray"
_COLOUR = (0.85, 0.2, 0.2, 0.6)
_Z = 0.01  # a hair above the floor, so the map draws over a grid at z = 0


class MapWriter:
    """Write snapshots into ``path`` (a partial file until ``close``; ``abort`` removes it)."""

    def __init__(self, path: str | Path) -> None:
        self.writer = LogWriter(Path(path), {"source": "replay"}).open()

    def snapshot(self, stamp_ns: int, rects: np.ndarray) -> None:
        """The map's (N, 4) boxes x0, y0, x1, y1 at ``stamp_ns``."""
        self.writer.write_raw(MAP_TOPIC, _TYPE, stamp_ns, cdr.encode_triangle_marker(
            stamp_ns, "map", "fars", 0, cdr.box_triangles(rects, _Z), _COLOUR))

    def close(self) -> None:
        self.writer.close()

    def abort(self) -> None:
        self.writer.abort()


def read_snapshots(path: str | Path, stamps: Iterable[int] | None = None,
                   error: type[Exception] = LogError) -> dict[int, np.ndarray]:
    """The snapshots' (N, 4) boxes by stamp: every one, or for each of ``stamps`` the last one
    at or before it (else the first), decoding only those. A damaged file raises ``error``
    with one line naming it."""
    from mcap.reader import make_reader

    path = Path(path)
    wanted = None if stamps is None else sorted(set(stamps))
    chosen: dict[int, tuple[int, bytes]] = {}
    try:
        with open(regular_file(path, error), "rb") as f:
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
    except error:
        raise
    except Exception as exc:  # mcap and the decoder raise many kinds on damaged input
        raise error(f"{path}: damaged map snapshots ({type(exc).__name__}: "
                    f"{str(exc)[:80]}); replay the log again") from None
