"""A foxglove-sdk WebSocket server with ROS message channels: what a replay serves to
Foxglove, and what a played log serves to a bridge.

Each server has a context of its own, so two in one process (a test's robot and a replay's
view) never share channels. Channels carry ROS 2 CDR with ``ros2msg`` schemas, or ROS 1
(``ros1`` with ``ros1msg``, as foxglove_bridge on ROS 1 serves them).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from functools import cache
from typing import Any

from ..errors import ConfigError
from ..logio import codecs

__all__ = ["Server"]


class _Listener:
    """Calls a latched channel's sender at each subscription to it."""

    def __init__(self) -> None:
        self.latched: dict[int, Callable[[], None]] = {}

    def on_subscribe(self, client, channel) -> None:
        callback = self.latched.get(channel.id)
        if callback is not None:
            callback()

    def on_unsubscribe(self, client, channel) -> None:
        pass


class Server:
    """``with Server(port=0) as server: channel = server.channel("/scan", LASER_SCAN)``."""

    def __init__(self, port: int = 8765, host: str = "127.0.0.1", name: str = "pafart") -> None:
        import foxglove

        if not (isinstance(port, int) and 0 <= port <= 65535):
            raise ConfigError(f"--port must be an integer in [0, 65535], got {port}")
        self.context = foxglove.Context()
        self._listener = _Listener()
        try:
            self._server = foxglove.start_server(name=name, host=host, port=port,
                                                 context=self.context,
                                                 server_listener=self._listener)
        except Exception as exc:  # the SDK raises its own kinds: address in use, no permission
            raise ConfigError(f"ws://{host}:{port}: cannot serve there ({str(exc)[:100]}); "
                              "choose another --port") from None
        self.host = host

    @property
    def port(self) -> int:
        return self._server.port

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def channel(self, topic: str, typename: str, ros: int = 2,
                latched: Callable[[], None] | None = None):
        """A channel of ROS type ``typename`` (``pkg/msg/Name``); ``latched()`` is called
        whenever a client subscribes to it, to send what a latched topic would."""
        from foxglove import Channel, Schema

        if ros == 2:
            encoding, schema = "cdr", Schema(name=typename, encoding="ros2msg",
                                             data=codecs.msgdef(typename).encode())
        else:
            package, _, name = typename.partition("/msg/")
            text = _ros1_store().generate_msgdef(typename, ros_version=1)[0]
            encoding, schema = "ros1", Schema(name=f"{package}/{name}", encoding="ros1msg",
                                              data=text.encode())
        channel = Channel(topic, message_encoding=encoding, schema=schema, context=self.context)
        if latched is not None:
            self._listener.latched[channel.id()] = latched
        return channel

    def json_channel(self, topic: str, schema: dict[str, Any]):
        from foxglove import Channel, Schema

        return Channel(topic, message_encoding="json", context=self.context, schema=Schema(
            name=schema.get("title", topic), encoding="jsonschema",
            data=json.dumps(schema).encode()))

    def close(self) -> None:
        self._server.stop()

    def __enter__(self) -> Server:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@cache
def _ros1_store():
    """rosbags' Noetic types, with tf2_msgs/TFMessage (which rosbags leaves out)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms",
                                      "tf2_msgs/msg/TFMessage"))
    return store
