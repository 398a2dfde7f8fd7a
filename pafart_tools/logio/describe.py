"""`info`: what a log holds, from its summary and its event stream."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..types import Event
from .reader import TopicInfo, open_log

__all__ = ["LogDescription", "describe_log"]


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
        for record in log.records(roles={"events"}):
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
