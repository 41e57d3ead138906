"""The live view of ``groundmap track --live-view``: a Foxglove WebSocket server of the tracking run.

Foxglove (the app, or anything speaking the Foxglove WebSocket protocol)
connects to ``ws://HOST:PORT`` and sees the robot on the map while it drives.
The server is the ``foxglove-sdk`` package's (its subprotocol is
``foxglove.sdk.v1``); each topic is a channel of ROS 2 messages (``ros2msg``
schema, ``cdr`` encoding) carrying the very bytes that go into the track
MCAP, so a live run and the file played back afterwards look the same.

Every channel a run will use is advertised before the server accepts a
client (a viewer that subscribes to a channel not yet advertised gets
``Unknown channel ID``). The last message of every channel is kept and sent
again when a client subscribes to it: a viewer that connects late (or
reconnects, or connected before the run began) gets the map, ``/tf_static``,
the current pose and the clock at once, as ROS 2's ``transient_local``
durability would give it. The SDK's Python binding does not say which sink
a client is (its ``Client`` carries only a client id), so a message cannot
be addressed to one client: a latched channel's last message (the map, the
grid, ``/tf_static``) is sent again on every subscription (the others see it
twice, which changes nothing), any other channel's only while the new
subscriber is its only one. The server speaks only the ``foxglove.sdk.v1``
subprotocol: a client asking for the older ``foxglove.websocket.v1`` is
refused (HTTP 400) by the SDK, and the run's log line for it names the
subprotocol the server wants (:class:`_NameTheSubprotocol`).
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from collections.abc import Iterable, Iterator

from ..datasets import _ros_messages as ros_messages
from ..datasets._session import Frame
from ..errors import UserError

#: The Foxglove WebSocket protocol's usual port.
DEFAULT_PORT = 8765
DEFAULT_HOST = "127.0.0.1"
#: The WebSocket subprotocol of the foxglove-sdk server (clients must ask for it).
SUBPROTOCOL = "foxglove.sdk.v1"
#: The SDK's logger, which reports a refused handshake.
SERVER_LOGGER = "foxglove.websocket.server"


class _NameTheSubprotocol(logging.Filter):
    """Adds to the SDK's "handshake failed" line why a client is usually refused: it did not ask for
    :data:`SUBPROTOCOL` (an older Foxglove client asks for ``foxglove.websocket.v1`` alone)."""

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        if "handshake failed" in message and SUBPROTOCOL not in message:
            record.msg, record.args = (f"{message} (the live view speaks the WebSocket subprotocol {SUBPROTOCOL} "
                                       "of the Foxglove SDK; a client asking only for the older "
                                       "foxglove.websocket.v1 is refused: use a current Foxglove app)"), None
        return True


class LiveView:
    """A Foxglove WebSocket server that publishes serialised ROS 2 messages (use as a context manager).

    Parameters
    ----------
    host : str
        Address to listen on (``0.0.0.0`` for other machines).
    port : int
        TCP port; 0 picks a free one (see :attr:`port`).
    name : str
        Server name shown by Foxglove.
    channels : iterable of (str, str, bool)
        ``(topic, type_name, latched)`` of every channel the run will use, advertised before the server
        accepts a client (e.g. :data:`methods.tracking._writer.CHANNELS`).

    Raises
    ------
    UserError
        The port cannot be bound (in use, or not allowed).
    """

    def __init__(self, *, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, name: str = "groundmap track",
                 channels=()):
        import foxglove
        from foxglove.websocket import Capability

        self._foxglove = foxglove
        self._context = foxglove.Context()
        self._channels: dict[str, object] = {}                 # topic -> foxglove.Channel
        self._latest: dict[int, tuple[bytes, int]] = {}        # channel id -> (data, stamp_ns)
        self._subscribers: dict[int, set[int]] = {}             # channel id -> client ids
        self._time_ns: int | None = None                        # the last time broadcast
        self._lock = threading.Lock()
        self._latched: set[str] = set()
        for topic, type_name, latched in channels:
            self._channel(topic, type_name)
            if latched:
                self._latched.add(topic)
        try:
            self._server = foxglove.start_server(name=name, host=host, port=int(port), context=self._context,
                                                 capabilities=[Capability.Time],
                                                 server_listener=_listener(self))
        except RuntimeError as exc:
            raise UserError(f"--port {port}: cannot serve the live view on {host}:{port} ({exc}); choose "
                            "another --port, or 0 for any free one") from None
        self._refusals = _NameTheSubprotocol()
        logging.getLogger(SERVER_LOGGER).addFilter(self._refusals)
        self.host = host
        self._closed = False

    @property
    def port(self) -> int:
        """The port listened on (the one picked when 0 was asked)."""
        return self._server.port

    @property
    def url(self) -> str:
        """``ws://`` address to open in Foxglove (Open connection → Foxglove WebSocket)."""
        return f"ws://{self.host}:{self.port}"

    def app_url(self) -> str | None:
        """A link that opens this server in the Foxglove web app."""
        return self._server.app_url()

    def publish(self, topic: str, type_name: str, stamp_ns: int, data: bytes) -> None:
        """Send one CDR-serialised message of ``type_name`` (:data:`datasets._ros_messages.DEFINITIONS`)
        on ``topic``, stamped ``stamp_ns``; the channel is advertised on first use."""
        channel = self._channel(topic, type_name)
        with self._lock:
            self._latest[channel.id()] = (data, int(stamp_ns))
        channel.log(data, log_time=int(stamp_ns))

    def broadcast_time(self, stamp_ns: int) -> None:
        """Tell the clients the current time (Foxglove's clock then follows the frames' stamps)."""
        with self._lock:
            self._time_ns = int(stamp_ns)
        self._server.broadcast_time(int(stamp_ns))

    def subscribed(self, client_id: int, channel_id: int) -> None:
        """A client has subscribed to a channel: give it the clock, and the channel's last message when
        the channel is latched or no other client watches it (the others have it already)."""
        with self._lock:
            watchers = self._subscribers.setdefault(channel_id, set())
            watchers.add(client_id)
            alone = watchers == {client_id}
            latest = self._latest.get(channel_id)
            topic = next((t for t, c in self._channels.items() if c.id() == channel_id), None)
            channel = self._channels.get(topic)
            time_ns = self._time_ns
        if time_ns is not None:
            self._server.broadcast_time(time_ns)   # the same time again changes no one's clock
        if (alone or topic in self._latched) and latest is not None and channel is not None:
            channel.log(latest[0], log_time=latest[1])

    def watchers(self, topic: str) -> int:
        """How many clients are subscribed to ``topic`` now."""
        channel = self._channels.get(topic)
        with self._lock:
            return 0 if channel is None else len(self._subscribers.get(channel.id(), ()))

    def unsubscribed(self, client_id: int, channel_id: int) -> None:
        """A client has unsubscribed from a channel (or disconnected)."""
        with self._lock:
            self._subscribers.get(channel_id, set()).discard(client_id)

    def _channel(self, topic: str, type_name: str):
        channel = self._channels.get(topic)
        if channel is None:
            schema = self._foxglove.Schema(name=type_name, encoding="ros2msg",
                                           data=ros_messages.definition(type_name))
            channel = self._foxglove.Channel(topic, schema=schema, message_encoding="cdr", context=self._context)
            with self._lock:
                self._channels[topic] = channel
        elif channel.schema_name() != type_name:
            raise ValueError(f"live view topic {topic} carries {channel.schema_name()}, not {type_name}")
        return channel

    def hold(self, *, out=sys.stderr) -> None:
        """Keep serving the last state until Ctrl-C (after a recorded session has ended)."""
        print(f"groundmap: the session has ended; the live view at {self.url} shows its last state "
              "until Ctrl-C", file=out, flush=True)
        try:
            while True:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass

    def close(self) -> None:
        """Stop the server; safe to call twice."""
        if not self._closed:
            self._closed = True
            self._server.stop()
            logging.getLogger(SERVER_LOGGER).removeFilter(self._refusals)

    def __enter__(self) -> "LiveView":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _listener(view: LiveView):
    """The server's listener, a :class:`foxglove.websocket.ServerListener` (whose protocol class answers
    every callback not named here) that keeps the view's subscriptions; made here so that importing this
    module does not import the SDK."""
    from foxglove.websocket import ServerListener

    class Listener(ServerListener):
        def on_subscribe(self, client, channel) -> None:
            view.subscribed(client.id, channel.id)

        def on_unsubscribe(self, client, channel) -> None:
            view.unsubscribed(client.id, channel.id)

    return Listener()


def paced(frames: Iterable[Frame], speed: float) -> Iterator[Frame]:
    """Yield recorded ``frames`` no faster than their stamps say, ``speed`` times real time.

    A live view of a recorded session played at full speed would flash past in
    a second; paced, it shows the drive as the robot made it. ``speed`` 0
    does not wait.
    """
    start_wall, start_stamp = None, None
    for frame in frames:
        if speed > 0:
            if start_wall is None:
                start_wall, start_stamp = time.monotonic(), frame.stamp_ns
            due = start_wall + (frame.stamp_ns - start_stamp) / 1e9 / speed
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        yield frame
