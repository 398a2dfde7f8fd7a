"""Messages of an advertised channel, decoded by the schema the server sent with it.

The schema is taken as the server gives it (a robot's own build of a message type decodes as
that build says), in a type store of its own per channel, so a ROS 1 and a ROS 2 definition of
one name never meet. ``cdr`` with ``ros2msg`` schemas (ROS 2) and ``ros1`` with ``ros1msg``
(ROS 1) are decoded; anything else is refused by name.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .protocol import Channel, ProtocolError

__all__ = ["DECODABLE", "decoder"]

DECODABLE = {("cdr", "ros2msg"), ("ros1", "ros1msg")}


def decoder(channel: Channel) -> Callable[[bytes], Any]:
    """A function from one message's bytes to the rosbags message object."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    kind = (channel.encoding, channel.schema_encoding)
    if kind not in DECODABLE:
        raise ProtocolError(f"{channel.topic}: messages in {channel.encoding!r} with "
                            f"{channel.schema_encoding or 'no'} schema are not decoded here "
                            "(cdr with ros2msg, ros1 with ros1msg)")
    store = get_typestore(Stores.EMPTY)
    name = channel.type
    try:
        store.register(get_types_from_msg(channel.schema, name))
    except Exception as exc:  # rosbags raises its own kinds on a schema it cannot parse
        raise ProtocolError(f"{channel.topic}: its {channel.schema_name} schema does not parse "
                            f"({type(exc).__name__}: {str(exc)[:80]})") from None
    if kind == ("cdr", "ros2msg"):
        return lambda data: store.deserialize_cdr(data, name)
    return lambda data: store.deserialize_ros1(data, name)
