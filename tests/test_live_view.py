"""The live view: a real Foxglove WebSocket server on loopback, read by a real WebSocket client."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from websockets.sync.client import connect

from groundmap.bench.live_view import SUBPROTOCOL, LiveView
from groundmap.datasets import ros_messages
from groundmap.datasets.errors import UserError
from groundmap.datasets.message_decoding import typestore
from groundmap.datasets.ros_encoding import Ros2Encoder
from groundmap.datasets.session import Pose, quaternion_to_yaw

#: Binary opcode of a message on a subscription (Foxglove WebSocket protocol).
MESSAGE_DATA = 1


class FoxgloveClient:
    """The client side of the protocol, as Foxglove speaks it: read the advertised channels, subscribe,
    receive message data."""

    def __init__(self, ws):
        self.ws = ws
        self.channels: dict[str, dict] = {}
        self.server_info = None

    def wait_for_topics(self, *topics: str) -> None:
        while not set(topics) <= set(self.channels):
            message = json.loads(self.ws.recv(timeout=10))
            if message["op"] == "serverInfo":
                self.server_info = message
            elif message["op"] == "advertise":
                self.channels.update({c["topic"]: c for c in message["channels"]})

    def subscribe(self, topic: str, subscription_id: int) -> None:
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": subscription_id, "channelId": self.channels[topic]["id"]}]}))

    def next_message(self, subscription_id: int) -> tuple[int, bytes]:
        """``(log time ns, payload)`` of the next message on the subscription (text messages skipped)."""
        while True:
            data = self.ws.recv(timeout=10)
            if isinstance(data, bytes) and data[0] == MESSAGE_DATA:
                sub, stamp = struct.unpack_from("<IQ", data, 1)
                if sub == subscription_id:
                    return stamp, data[13:]


def foxglove_client(url: str):
    """A WebSocket connection asking for the foxglove-sdk subprotocol (a context manager)."""
    return connect(url, subprotocols=[SUBPROTOCOL], open_timeout=10)


def test_a_client_that_subscribes_late_receives_the_pose_with_its_covariance():
    encoder = Ros2Encoder()
    covariance = np.array([[4e-6, 1e-6, 0.0], [1e-6, 9e-6, 0.0], [0.0, 0.0, 1e-4]])
    stamp = 1_700_000_000_123_456_789
    with LiveView(port=0) as view:
        # published before anyone listens: the subscriber gets it when it subscribes
        view.publish("/groundmap/pose_cov", ros_messages.POSE_WITH_COVARIANCE_STAMPED, stamp,
                     encoder.pose_with_covariance(stamp, Pose(1.25, -0.5, 0.3), covariance, "floor"))
        with foxglove_client(view.url) as ws:
            client = FoxgloveClient(ws)
            client.wait_for_topics("/groundmap/pose_cov")
            channel = client.channels["/groundmap/pose_cov"]
            assert (channel["encoding"], channel["schemaEncoding"]) == ("cdr", "ros2msg")
            assert channel["schemaName"] == ros_messages.POSE_WITH_COVARIANCE_STAMPED
            client.subscribe("/groundmap/pose_cov", 3)
            log_time, payload = client.next_message(3)
            # and a pose published while subscribed arrives too
            view.publish("/groundmap/pose_cov", ros_messages.POSE_WITH_COVARIANCE_STAMPED, stamp + 1,
                         encoder.pose_with_covariance(stamp + 1, Pose(1.5, -0.5, 0.3), covariance, "floor"))
            later_time, later = client.next_message(3)
    assert log_time == stamp and later_time == stamp + 1
    message = typestore().deserialize_cdr(payload, ros_messages.POSE_WITH_COVARIANCE_STAMPED)
    assert (message.header.stamp.sec, message.header.stamp.nanosec) == divmod(stamp, 1_000_000_000)
    assert message.header.frame_id == "floor"
    p = message.pose.pose
    assert (p.position.x, p.position.y) == (1.25, -0.5)
    o = p.orientation
    assert quaternion_to_yaw(o.x, o.y, o.z, o.w) == pytest.approx(0.3)
    full = message.pose.covariance.reshape(6, 6)
    assert full[np.ix_((0, 1, 5), (0, 1, 5))] == pytest.approx(covariance)
    assert full[2:5].sum() == 0.0   # height, roll, pitch fixed by the floor
    assert typestore().deserialize_cdr(later, ros_messages.POSE_WITH_COVARIANCE_STAMPED).pose.pose.position.x == 1.5


def test_a_port_in_use_is_one_clear_error():
    with LiveView(port=0) as view:
        with pytest.raises(UserError, match=f"--port {view.port}: cannot serve"):
            LiveView(port=view.port)
