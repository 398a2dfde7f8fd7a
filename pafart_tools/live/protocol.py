"""The Foxglove WebSocket protocol, the half a subscribing client needs.

ROS 1 and ROS 2 robots serve it with foxglove_bridge (subprotocol ``foxglove.websocket.v1``),
foxglove-sdk servers as ``foxglove.sdk.v1``; the messages used here are the same in both: the
server's JSON ``serverInfo``, ``advertise``, ``unadvertise`` and ``status``, the client's
``subscribe``, and the server's binary Message Data (opcode 1: subscription id u32, receive
time u64 ns, payload; little-endian). A server is outside input: whatever it sends is checked
here and anything malformed is one ``ProtocolError``.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from typing import Any

from ..errors import LogError
from ..inputs import finite_number

__all__ = ["SUBPROTOCOLS", "Channel", "ProtocolError", "parse_binary", "parse_text",
           "subscribe", "type_name"]

SUBPROTOCOLS = ("foxglove.websocket.v1", "foxglove.sdk.v1")
MESSAGE_DATA = 0x01
_MESSAGE_HEADER = struct.Struct("<BIQ")
# foxglove_bridge left schemaEncoding out before it was part of the protocol: the message
# encoding names it
_SCHEMA_ENCODINGS = {"cdr": "ros2msg", "ros1": "ros1msg", "json": "jsonschema"}


class ProtocolError(LogError):
    """The server sent something the protocol does not allow."""


@dataclass(frozen=True)
class Channel:
    """One advertised channel: ``encoding`` of its messages, ``schema`` text or base64."""

    id: int
    topic: str
    encoding: str
    schema_name: str
    schema_encoding: str
    schema: str

    @property
    def type(self) -> str:
        """The ROS 2 type name (``pkg/msg/Name``), whatever ROS the server speaks."""
        return type_name(self.schema_name)


def type_name(name: str) -> str:
    """``sensor_msgs/LaserScan`` (ROS 1) and ``sensor_msgs/msg/LaserScan`` (ROS 2) alike as
    the latter."""
    package, _, rest = name.partition("/")
    return f"{package}/msg/{rest.rpartition('/')[2]}" if rest else name


def _id(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 2**32


def _channel(raw: Any) -> Channel:
    if not isinstance(raw, dict):
        raise ProtocolError(f"an advertised channel is not a JSON object: {str(raw)[:60]}")
    for key in ("topic", "encoding", "schemaName"):
        if not isinstance(raw.get(key), str):
            raise ProtocolError(f"advertised channel {str(raw.get('id'))[:20]} has no text "
                                f"{key!r}")
    if not _id(raw.get("id")):
        raise ProtocolError(f"advertised channel {raw['topic'][:60]!r} has no integer id")
    schema = raw.get("schema", "")
    encoding = raw.get("schemaEncoding") or _SCHEMA_ENCODINGS.get(raw["encoding"], "")
    if not isinstance(schema, str) or not isinstance(encoding, str):
        raise ProtocolError(f"advertised channel {raw['topic'][:60]!r}: schema and "
                            "schemaEncoding must be text")
    return Channel(raw["id"], raw["topic"], raw["encoding"], raw["schemaName"], encoding, schema)


def parse_text(text: str | bytes) -> tuple[str, Any]:
    """``(op, value)`` of a JSON message: ``advertise`` gives its ``Channel`` list,
    ``unadvertise`` the channel ids, ``status`` ``(level, message)``; any other op its
    object as it is."""
    try:
        message = json.loads(text)
    except (ValueError, RecursionError):
        raise ProtocolError(f"a text message is not JSON: {str(text)[:60]!r}") from None
    if not isinstance(message, dict) or not isinstance(message.get("op"), str):
        raise ProtocolError(f"a text message has no 'op': {str(text)[:60]!r}")
    op = message["op"]
    if op == "advertise":
        channels = message.get("channels")
        if not isinstance(channels, list):
            raise ProtocolError("advertise without a 'channels' list")
        return op, [_channel(c) for c in channels]
    if op == "unadvertise":
        ids = message.get("channelIds")
        if not (isinstance(ids, list) and all(_id(i) for i in ids)):
            raise ProtocolError("unadvertise without a list of channel ids")
        return op, ids
    if op == "status":
        level, text = message.get("level"), message.get("message")
        if not (finite_number(level) and isinstance(text, str)):
            raise ProtocolError("status without a numeric level and a text message")
        return op, (int(level), text)
    return op, message


def parse_binary(data: bytes) -> tuple[int, int, memoryview] | None:
    """``(subscription id, receive time ns, payload)`` of a Message Data frame; None for the
    other binary opcodes (time, service responses), which a recorder ignores."""
    if not data:
        raise ProtocolError("an empty binary message")
    if data[0] != MESSAGE_DATA:
        return None
    if len(data) < _MESSAGE_HEADER.size:
        raise ProtocolError(f"a message-data frame of {len(data)} bytes is shorter than its "
                            f"{_MESSAGE_HEADER.size}-byte header")
    _, subscription, stamp = _MESSAGE_HEADER.unpack_from(data)
    return subscription, stamp, memoryview(data)[_MESSAGE_HEADER.size:]


def subscribe(subscriptions: dict[int, int]) -> str:
    """The ``subscribe`` request for ``{subscription id: channel id}``."""
    return json.dumps({"op": "subscribe", "subscriptions": [
        {"id": sid, "channelId": cid} for sid, cid in subscriptions.items()]})
