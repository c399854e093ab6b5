"""``pointcog run --live``: the run's ROS 2 messages served over Foxglove's WebSocket protocol (extra ``live``).

:class:`LiveSink` is a sink of :class:`sim.data.bag.RosStream`: every topic of the bag becomes a channel
with the message's ROS 2 definition as its schema (``ros2msg``) and its CDR bytes as messages, so Foxglove
(``ws://HOST:PORT``, "Open connection" -> "Foxglove WebSocket") shows the same topics, frames and types as
the bag. Messages are logged with the simulation clock's stamps.
"""

from __future__ import annotations

import threading
from typing import Any

from pointcog import bag as rb

INSTALL = "pip install 'pointcog[live]'"
DEFAULT_PORT = 8765


def _foxglove() -> Any:
    from sim.loop.episode import RunError

    try:
        import foxglove
    except ImportError as exc:
        raise RunError(f"--live needs the Foxglove SDK (foxglove-sdk), which is not installed: {INSTALL}") from exc
    return foxglove


class _Listener:
    """Sets ``event`` when a client subscribes to a channel."""

    def __init__(self, event: threading.Event) -> None:
        self.event = event

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self.event.set()


class LiveSink:
    """A Foxglove WebSocket server (``port`` 0: a free one, see :attr:`port`) with one channel per topic, all of
    :data:`pointcog.bag.TOPIC_TYPES` advertised at once (a client sees every topic before the run publishes)."""

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, name: str = "pointcog") -> None:
        from sim.loop.episode import RunError

        self.fg = _foxglove()
        self.context = self.fg.Context()
        self.subscribed = threading.Event()
        listener = _Listener(self.subscribed)
        try:
            self.server = self.fg.start_server(name=name, host=host, port=port, context=self.context, server_listener=listener)
        except Exception as exc:  # the SDK raises its own error when the port is taken
            raise RunError(f"--live: cannot serve on {host}:{port}: {exc}") from None
        self.channels: dict[str, Any] = {}
        for topic, msgtype in rb.TOPIC_TYPES.items():
            self.channel(topic, msgtype)

    def wait_for_client(self, timeout_s: float) -> bool:
        """Block until a client subscribes to a channel (Foxglove connected), at most ``timeout_s``; True if one did."""
        return self.subscribed.wait(timeout_s)

    @property
    def port(self) -> int:
        port = self.server.port  # a property in foxglove-sdk 0.30, a method in some releases
        return int(port() if callable(port) else port)

    @property
    def url(self) -> str:
        return f"ws://127.0.0.1:{self.port}"

    def channel(self, topic: str, msgtype: str) -> Any:
        """The topic's channel, advertised on first use with the message's ROS 2 definition."""
        ch = self.channels.get(topic)
        if ch is None:
            text, _ = rb.typestore().generate_msgdef(msgtype, ros_version=2)
            schema = self.fg.Schema(name=msgtype, encoding="ros2msg", data=text.encode())
            ch = self.fg.Channel(topic, schema=schema, message_encoding="cdr", context=self.context)
            self.channels[topic] = ch
        return ch

    def write(self, topic: str, msgtype: str, data: bytes, t_ns: int) -> None:
        self.channel(topic, msgtype).log(data, log_time=int(t_ns))

    def close(self) -> None:
        if self.server is not None:
            self.server.stop()
            self.server = None
