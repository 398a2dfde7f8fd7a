"""`info`: what a log holds, from its summary and its event stream."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import LogError
from ..inputs import regular_file
from ..types import Event
from .reader import TopicInfo, open_log

__all__ = ["ChannelInfo", "LogDescription", "McapDescription", "describe_log", "describe_mcap"]


@dataclass
class LogDescription:
    path: Path
    format_version: int
    start_ns: int
    end_ns: int
    topics: list[TopicInfo]
    metadata: dict[str, Any]
    trials: list[dict] = field(default_factory=list)
    changes: list[dict] = field(default_factory=list)
    stuck: int = 0

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9

    def rate_hz(self, topic: TopicInfo) -> float:
        return (topic.count - 1) / self.duration_s if self.duration_s > 0 and topic.count > 1 \
            else 0.0


def describe_log(path: str | Path) -> LogDescription:
    """Read a log's summary, metadata, trials and world changes (not its scans)."""
    with open_log(path) as log:
        start, end = log.time_range_ns()
        info = LogDescription(Path(path), log.format_version, start, end, log.topics(),
                              log.metadata)
        trials: dict[int, dict] = {}
        # the true world's updates are read too, to be checked (few: one per change)
        for record in log.records(roles={"events", "truth_world"}):
            if not isinstance(record, Event):
                continue
            if record.kind == "trial_start":
                trials[record.data["trial"]] = {"trial": record.data["trial"],
                                                "t_start": record.stamp_ns / 1e9}
            elif record.kind == "trial_end":
                trials.setdefault(record.data["trial"], {}).update(record.data)
            elif record.kind == "world_change":
                info.changes.append({"t": record.stamp_ns / 1e9, **record.data})
            elif record.kind == "stuck":
                info.stuck += 1
        info.trials = [trials[k] for k in sorted(trials)]
    return info


@dataclass
class ChannelInfo:
    topic: str
    type: str  # the schema's name ("" without a schema)
    schema_encoding: str
    message_encoding: str
    count: int


@dataclass
class McapDescription:
    """Any MCAP file, as ``mcap info`` describes it."""

    path: Path
    profile: str
    library: str
    start_ns: int
    end_ns: int
    channels: list[ChannelInfo]
    chunks: int
    compression: dict[str, int]  # chunks per compression ("" is none)
    attachments: int
    metadata: list[str]  # the names of its metadata records
    indexed: bool  # counts from the summary; else read message by message

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9

    def rate_hz(self, channel: ChannelInfo) -> float:
        return (channel.count - 1) / self.duration_s if self.duration_s > 0 and \
            channel.count > 1 else 0.0

    @property
    def import_hint(self) -> str:
        """How to make a pafart log of it, or why it cannot be one."""
        scans = [ch.topic for ch in self.channels if ch.type in _LASER_SCAN]
        if not scans:
            return ("It has no sensor_msgs/LaserScan topic, which a pafart log needs; "
                    "`pafart import --help` lists what can be imported.")
        pick = "" if len(scans) == 1 else f" --scan-topic {scans[0]}"
        return (f"Import it with `pafart import rosbag {self.path} -o LOG.mcap{pick}` "
                f"(LaserScan on {', '.join(scans)}).")


_LASER_SCAN = ("sensor_msgs/msg/LaserScan", "sensor_msgs/LaserScan")


def describe_mcap(path: str | Path) -> McapDescription:
    """Topics, types, counts, time span, chunks and compression of any readable MCAP file:
    from its summary, or, for a file without one, by reading it through."""
    from mcap.reader import make_reader

    path = Path(path)
    try:
        with open(regular_file(path, LogError), "rb") as f:
            reader = make_reader(f)
            header = reader.get_header()
            summary = reader.get_summary()
            if summary is not None and summary.statistics is not None:
                stats = summary.statistics
                counts = dict(stats.channel_message_counts)
                start, end = stats.message_start_time, stats.message_end_time
                channels, schemas = summary.channels, summary.schemas
                compression: dict[str, int] = {}
                for index in summary.chunk_indexes:
                    compression[index.compression] = compression.get(index.compression, 0) + 1
                chunks, attachments = stats.chunk_count, stats.attachment_count
                names = [m.name for m in summary.metadata_indexes]
                indexed = True
            else:
                counts, channels, schemas = {}, {}, {}
                start = end = None
                for schema, channel, message in reader.iter_messages(log_time_order=False):
                    channels[channel.id] = channel
                    if schema is not None:
                        schemas[schema.id] = schema
                    counts[channel.id] = counts.get(channel.id, 0) + 1
                    t = message.log_time
                    start = t if start is None else min(start, t)
                    end = t if end is None else max(end, t)
                f.seek(0)
                names = [m.name for m in make_reader(f).iter_metadata()]
                chunks, attachments, compression, indexed = 0, 0, {}, False
    except LogError:
        raise
    except Exception as exc:  # mcap raises many kinds on damaged input
        raise LogError(f"{path}: not a readable MCAP file ({type(exc).__name__}: "
                       f"{str(exc)[:80]}); if it was cut off mid-write, `pafart recover` "
                       "keeps its complete chunks") from None
    infos = []
    for cid, channel in sorted(channels.items()):
        schema = schemas.get(channel.schema_id)
        infos.append(ChannelInfo(channel.topic, schema.name if schema else "",
                                 schema.encoding if schema else "", channel.message_encoding,
                                 counts.get(cid, 0)))
    return McapDescription(path, header.profile, header.library, start or 0, end or 0, infos,
                           chunks, compression, attachments, names, indexed)
