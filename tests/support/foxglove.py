"""A real Foxglove WebSocket client for the live-view tests."""

from __future__ import annotations

import json
import struct

from websockets.sync.client import connect

from groundmap.bench._live_view import SUBPROTOCOL

#: Binary opcodes of a message on a subscription and of the server's time (Foxglove WebSocket protocol).
MESSAGE_DATA, TIME = 1, 2


class FoxgloveClient:
    """The client side of the protocol, as Foxglove speaks it: read the advertised channels, subscribe,
    receive message data."""

    def __init__(self, ws):
        self.ws = ws
        self.channels: dict[str, dict] = {}
        self.server_info = None
        self.early: list[bytes] = []   # messages received while waiting for the time
        self.statuses: list[str] = []  # the server's status messages, e.g. "Unknown channel ID"

    def wait_for_topics(self, *topics: str) -> None:
        while not set(topics) <= set(self.channels):
            message = json.loads(self.ws.recv(timeout=10))
            if message["op"] == "status":
                self.statuses.append(message["message"])
            elif message["op"] == "serverInfo":
                self.server_info = message
            elif message["op"] == "advertise":
                self.channels.update({c["topic"]: c for c in message["channels"]})

    def subscribe(self, topic: str, subscription_id: int) -> None:
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": subscription_id, "channelId": self.channels[topic]["id"]}]}))

    def next_message(self, subscription_id: int) -> tuple[int, bytes]:
        """``(log time ns, payload)`` of the next message on the subscription (text messages skipped)."""
        while True:
            data = self.early.pop(0) if self.early else self.ws.recv(timeout=10)
            if isinstance(data, bytes) and data[0] == MESSAGE_DATA:
                sub, stamp = struct.unpack_from("<IQ", data, 1)
                if sub == subscription_id:
                    return stamp, data[13:]

    def next_time(self) -> int:
        """The next time the server broadcasts (ns); messages that come first are kept for later (the
        server sends the time and the data on queues of their own)."""
        while True:
            data = self.ws.recv(timeout=10)
            if isinstance(data, bytes) and data[0] == TIME:
                return struct.unpack_from("<Q", data, 1)[0]
            if isinstance(data, bytes) and data[0] == MESSAGE_DATA:
                self.early.append(data)

    def stamps(self, subscription_id: int, until: int) -> list[int]:
        """Log times of every message received on the subscription up to the one stamped ``until``."""
        got: list[int] = []
        while until not in got:
            got.append(self.next_message(subscription_id)[0])
        return got


def foxglove_client(url: str):
    """A WebSocket connection asking for the foxglove-sdk subprotocol (a context manager)."""
    return connect(url, subprotocols=[SUBPROTOCOL], open_timeout=10)
