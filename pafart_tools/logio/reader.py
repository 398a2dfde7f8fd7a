"""Read ``log.mcap`` as a stream of numpy-friendly records, in bounded memory.

    with open_log("run.mcap") as log:
        log.metadata["world_bounds"]
        for record in log.records():      # Step | WorldUpdate | Event, in time order
            ...

Messages sharing one stamp (laser, IR, odometry, ground-truth pose) are grouped into one
``Step``. The reader decodes by message type; topic names can be overridden for logs from other
sources.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import LogError, NotAPafartLog
from ..inputs import regular_file
from ..types import Event, PartitionCells, Plan, Scan, Step, WorldUpdate
from . import codecs
from . import contract as c
from .chunks import chunks_in_order, iter_chunk_messages
from .validate import check_event, check_metadata, check_pose, check_scan, check_world

__all__ = ["LogReader", "TopicInfo", "open_log"]

_STEP_ROLES = ("scan", "ir", "odom", "truth_pose")


@dataclass(frozen=True)
class TopicInfo:
    topic: str
    type: str
    count: int


def open_log(path: str | Path, **topics: str) -> LogReader:
    """Open a log for reading (use as a context manager).

    ``topics`` overrides topic names by role: ``scan``, ``ir``, ``odom``, ``truth_pose``,
    ``truth_world``, ``events``.
    """
    return LogReader(path, **topics)


class LogReader:
    def __init__(self, path: str | Path, *, scan: str = c.SCAN, ir: str = c.IR,
                 odom: str = c.ODOM, truth_pose: str = c.TRUTH_POSE,
                 truth_world: str = c.TRUTH_WORLD, events: str = c.EVENTS) -> None:
        self.path = Path(path)
        self._roles = {scan: "scan", ir: "ir", odom: "odom", truth_pose: "truth_pose",
                       truth_world: "truth_world", events: "events", c.PLAN: "plan",
                       c.PARTITION: "partition"}
        self._file = None
        self._reader = None
        self.metadata: dict[str, Any] = {}
        self._summary = None

    # ---- lifetime --------------------------------------------------------------------------

    def open(self) -> LogReader:
        from mcap.reader import make_reader

        try:
            regular_file(self.path, LogError)
            self._file = open(self.path, "rb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise LogError(f"{self.path}: cannot open: {exc.strerror or exc}") from None
        try:
            self._reader = make_reader(self._file)
            self._summary = self._reader.get_summary()
            raw = None  # records merge in file order: a live recording adds its bounds later
            for m in self._reader.iter_metadata():
                if m.name == c.METADATA_NAME:
                    raw = {**(raw or {}), **m.metadata}
        except Exception as exc:  # mcap raises many kinds on damaged input
            self.close()
            with open(self.path, "rb") as f:
                mcap_magic = f.read(8) == b"\x89MCAP0\r\n"
            hint = (f"; if it was cut off mid-write, `pafart recover {self.path} -o NEW.mcap` "
                    "keeps its complete chunks") if mcap_magic else ""
            raise LogError(f"{self.path}: not a readable MCAP log ({_why(exc)}){hint}") from None
        if raw is None:
            self.close()
            raise NotAPafartLog(f"{self.path}: has no '{c.METADATA_NAME}' metadata record; "
                                "import other logs with `pafart import` (`pafart info` "
                                "describes any MCAP file)")
        version = raw.get("format_version")
        if version != str(c.FORMAT_VERSION):
            self.close()
            raise LogError(f"{self.path}: log format version {version!r} is not known to this "
                           f"tool (it reads version {c.FORMAT_VERSION}); upgrade pafart-tools")
        try:
            self.metadata = check_metadata({k: _decode(v) for k, v in raw.items()}, self.path)
        except LogError:
            self.close()
            raise
        return self

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
        self._file = None
        self._reader = None

    def __enter__(self) -> LogReader:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- summary ---------------------------------------------------------------------------

    @property
    def format_version(self) -> int:
        return int(self.metadata["format_version"])

    def topics(self) -> list[TopicInfo]:
        """Topics with their message types and counts (from the MCAP summary)."""
        if self._summary is None:
            return []
        counts = self._summary.statistics.channel_message_counts if \
            self._summary.statistics else {}
        out = []
        for cid, channel in sorted(self._summary.channels.items()):
            schema = self._summary.schemas.get(channel.schema_id)
            out.append(TopicInfo(channel.topic, schema.name if schema else "",
                                 counts.get(cid, 0)))
        return out

    def time_range_ns(self) -> tuple[int, int]:
        stats = self._summary.statistics if self._summary else None
        if stats is None:
            return 0, 0
        return stats.message_start_time, stats.message_end_time

    # ---- records ---------------------------------------------------------------------------

    def records(self, start_ns: int | None = None, stop_ns: int | None = None,
                roles: set[str] | None = None
                ) -> Iterator[Step | WorldUpdate | Event | Plan | PartitionCells]:
        """Steps, world updates, events, and (goal mode) plans and partitions, with stamps in
        ``[start_ns, stop_ns)``. ``roles`` limits them: scan, ir, odom, truth_pose,
        truth_world, events, plan, partition."""
        if self._reader is None:
            raise LogError(f"{self.path}: read before open()")
        wanted = [t for t, r in self._roles.items() if roles is None or r in roles]
        pending: dict[str, Any] = {}
        stamp = None
        try:
            for topic, t, data in self._messages(wanted, start_ns, stop_ns):
                role = self._roles[topic]
                if pending and (t != stamp or role not in _STEP_ROLES):
                    yield _step(stamp, pending)
                    pending = {}
                stamp = t
                if role == "scan" or role == "ir":
                    pending[role] = check_scan(codecs.decode_laser_scan(data),
                                               "laser" if role == "scan" else "IR", t, self.path)
                elif role == "odom":
                    pending[role] = check_pose(codecs.decode_odometry_pose(data)[1], role, t,
                                               self.path)
                elif role == "truth_pose":
                    pending[role] = check_pose(codecs.decode_pose_stamped(data)[1], "true", t,
                                               self.path)
                elif role == "truth_world":
                    update = _world(t, data)
                    check_world(update.added, t, self.path)
                    yield update
                elif role == "plan":
                    message = codecs.typestore().deserialize_cdr(data, c.TOPIC_TYPES[c.PLAN])
                    yield Plan(t, np.array([(p.pose.position.x, p.pose.position.y)
                                            for p in message.poses]).reshape(-1, 2))
                elif role == "partition":
                    cells = codecs.outline_boxes(codecs.decode_triangle_points(data))
                    yield PartitionCells(t, cells)
                else:
                    yield _event(t, data, self.path)
        except LogError:
            raise
        except Exception as exc:
            raise LogError(f"{self.path}: damaged log ({_why(exc)})") from None
        if pending:
            yield _step(stamp, pending)

    def _messages(self, topics: list[str], start_ns: int | None, stop_ns: int | None
                  ) -> Iterator[tuple[str, int, bytes | memoryview]]:
        """(topic, log time, payload) in time order: the fast chunk loop on an indexed log whose
        chunks do not overlap in time, mcap's own ordered reader otherwise."""
        summary = self._summary
        chunks = chunks_in_order(summary) if summary and summary.chunk_indexes else None
        if chunks is None:
            for _, channel, message in self._reader.iter_messages(
                topics=topics, start_time=start_ns, end_time=stop_ns, log_time_order=True
            ):
                yield channel.topic, message.log_time, message.data
            return
        ids = {cid: ch.topic for cid, ch in summary.channels.items() if ch.topic in topics}
        for cid, log_time, data in iter_chunk_messages(self._file, chunks, set(ids), start_ns,
                                                       stop_ns):
            yield ids[cid], log_time, data

    def steps(self, start_ns: int | None = None, stop_ns: int | None = None) -> Iterator[Step]:
        """Only the sensor steps."""
        roles = {"scan", "ir", "odom", "truth_pose"}
        yield from self.records(start_ns, stop_ns, roles)  # type: ignore[misc]

    def scans(self, start_ns: int | None = None, stop_ns: int | None = None) -> Iterator[Scan]:
        """Only the laser scans, the fastest way through a log."""
        for record in self.records(start_ns, stop_ns, {"scan"}):
            yield record.laser  # type: ignore[union-attr]


def _step(stamp: int, pending: dict[str, Any]) -> Step:
    return Step(stamp, pending.get("scan"), pending.get("ir"), pending.get("odom"),
                pending.get("truth_pose"))


def _world(stamp: int, data: bytes) -> WorldUpdate:
    message = codecs.typestore().deserialize_cdr(data, c.TOPIC_TYPES[c.TRUTH_WORLD])
    added: dict[str, tuple[float, float, float, float]] = {}
    removed: list[str] = []
    for m in message.markers:
        if m.action == 2:  # DELETE
            removed.append(m.ns)
        else:
            added[m.ns] = _marker_rect(m)
    return WorldUpdate(stamp, added, tuple(removed))


def _marker_rect(marker: Any) -> tuple[float, float, float, float]:
    """The exact rectangle our writer keeps in ``text``; else the CUBE's centre and scale."""
    try:
        x0, y0, x1, y1 = json.loads(marker.text)["rect"]
        return float(x0), float(y0), float(x1), float(y1)
    except (ValueError, KeyError, TypeError):
        cx, cy = marker.pose.position.x, marker.pose.position.y
        hx, hy = marker.scale.x / 2, marker.scale.y / 2
        return cx - hx, cy - hy, cx + hx, cy + hy


def _event(stamp: int, data: bytes, path: Path) -> Event:
    text = codecs.typestore().deserialize_cdr(data, c.TOPIC_TYPES[c.EVENTS]).data
    payload = json.loads(text)
    kind = payload.pop("kind", "unknown") if isinstance(payload, dict) else None
    check_event(kind, payload, stamp, path)
    return Event(stamp, kind, payload)


def _decode(value: str) -> Any:
    try:
        return json.loads(value)
    except ValueError:
        return value


def _why(exc: Exception) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
