"""The live view: a real Foxglove WebSocket server on loopback, read by a real WebSocket client."""

from __future__ import annotations

import json
import logging
import struct
import subprocess
import sys
import time

import numpy as np
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from groundmap.bench._live_view import SUBPROTOCOL, LiveView
from groundmap.datasets import _ros_messages as ros_messages
from groundmap.datasets._message_decoding import typestore
from groundmap.datasets._ros_encoding import Ros2Encoder
from groundmap.datasets._session import Pose, quaternion_to_yaw
from groundmap.errors import UserError
from support.foxglove import MESSAGE_DATA, FoxgloveClient, foxglove_client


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


def _pose(stamp: int, x: float) -> bytes:
    return Ros2Encoder().pose_with_covariance(stamp, Pose(x, 0.0, 0.0), np.eye(3) * 1e-6, "floor")


def _wait_for(condition, what: str) -> None:
    for _ in range(200):
        if condition():
            return
        time.sleep(0.05)
    raise AssertionError(f"gave up waiting for {what}")


TOPIC = "/groundmap/pose_cov"


def test_a_client_that_disconnects_logs_no_error_and_a_second_viewer_duplicates_nothing(caplog):
    caplog.set_level(logging.INFO)
    with LiveView(port=0) as view:
        view.broadcast_time(10)
        view.publish(TOPIC, ros_messages.POSE_WITH_COVARIANCE_STAMPED, 10, _pose(10, 1.0))
        with foxglove_client(view.url) as first_ws:
            first = FoxgloveClient(first_ws)
            first.wait_for_topics(TOPIC)
            first.subscribe(TOPIC, 1)
            assert first.next_time() == 10   # the clock, to a client that joins after it was set
            with foxglove_client(view.url) as second_ws:   # (connected now: the first's clock was not for it)
                second = FoxgloveClient(second_ws)
                second.wait_for_topics(TOPIC)
                second.subscribe(TOPIC, 7)
                assert second.next_time() == 10   # its subscription is in place
                view.broadcast_time(11)
                view.publish(TOPIC, ros_messages.POSE_WITH_COVARIANCE_STAMPED, 11, _pose(11, 2.0))
                # the first viewer saw each pose once; the second, which joined a watched channel, the new one
                assert first.stamps(1, until=11) == [10, 11]
                assert second.stamps(7, until=11) == [11]
                assert view.watchers(TOPIC) == 2
        # both gone: a viewer that comes now is the channel's only one and gets the last pose at once
        _wait_for(lambda: view.watchers(TOPIC) == 0,
                  "the server to see both clients leave")
        with foxglove_client(view.url) as ws:
            late = FoxgloveClient(ws)
            late.wait_for_topics(TOPIC)
            late.subscribe(TOPIC, 2)
            assert late.next_message(2)[0] == 11
    # (the SDK logs a listener's failures, such as a missing on_unsubscribe, as errors)
    assert [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING] == []


def _received(client: FoxgloveClient, until: dict[int, int]) -> dict[int, list[int]]:
    """Log times per subscription, read until subscription ``k`` has a message stamped ``until[k]``."""
    got: dict[int, list[int]] = {k: [] for k in until}
    while any(until[k] not in got[k] for k in until):
        data = client.early.pop(0) if client.early else client.ws.recv(timeout=10)
        if isinstance(data, bytes) and data[0] == MESSAGE_DATA:
            sub, stamp = struct.unpack_from("<IQ", data, 1)
            got.setdefault(sub, []).append(stamp)
        elif isinstance(data, str) and json.loads(data)["op"] == "status":
            client.statuses.append(json.loads(data)["message"])
    return got


def test_two_viewers_one_there_before_the_start_both_get_the_map_tf_static_and_every_pose():
    from groundmap.methods.tracking._writer import CHANNELS, GRID_TOPIC, MAP_TOPIC, POSE_TOPIC

    encoder = Ros2Encoder()
    latched = (MAP_TOPIC, "/tf_static", GRID_TOPIC)
    with LiveView(port=0, channels=CHANNELS) as view:
        with foxglove_client(view.url) as early_ws:
            early = FoxgloveClient(early_ws)
            # every channel is advertised before anything is published: no unknown channel to subscribe to
            early.wait_for_topics(*(topic for topic, _, _ in CHANNELS))
            for k, topic in enumerate((*latched, POSE_TOPIC), start=1):
                early.subscribe(topic, k)
            _wait_for(lambda: view.watchers(POSE_TOPIC) == 1, "the early viewer's subscriptions")
            view.broadcast_time(5)
            view.publish(MAP_TOPIC, ros_messages.COMPRESSED_IMAGE, 5,
                         encoder.compressed_image(5, "png", np.frombuffer(b"\x89PNG", np.uint8), "map_px"))
            view.publish("/tf_static", ros_messages.TF_MESSAGE, 5,
                         encoder.tf_message(5, [("base_link", "camera_optical_frame", (0.12, 0, 0.3),
                                                 (0.7071, -0.7071, 0, 0))]))
            view.publish(GRID_TOPIC, ros_messages.OCCUPANCY_GRID, 5,
                         encoder.occupancy_grid(5, "map", 0.00125, Pose(0, 0, 0), np.zeros((2, 3), np.int8)))
            for stamp in (5, 6):
                view.publish(POSE_TOPIC, ros_messages.POSE_STAMPED, stamp,
                             encoder.pose_stamped(stamp, Pose(0.1 * stamp, 0, 0), "map"))
            with foxglove_client(view.url) as late_ws:
                late = FoxgloveClient(late_ws)
                late.wait_for_topics(*latched, POSE_TOPIC)
                for k, topic in enumerate((*latched, POSE_TOPIC), start=11):
                    late.subscribe(topic, k)
                _wait_for(lambda: view.watchers(POSE_TOPIC) == 2, "the late viewer's subscriptions")
                view.publish(POSE_TOPIC, ros_messages.POSE_STAMPED, 7, encoder.pose_stamped(7, Pose(0.7, 0, 0), "map"))
                # the map, /tf_static and the grid sent again to the new viewer, and the poses from its start
                late_got = _received(late, {11: 5, 12: 5, 13: 5, 14: 7})
            early_got = _received(early, {1: 5, 2: 5, 3: 5, 4: 7})
    assert all(late_got[k] == [5] for k in (11, 12, 13)) and late_got[14] == [7]
    assert all(5 in early_got[k] for k in (1, 2, 3))
    assert early_got[4] == [5, 6, 7]       # every pose, each once


def _one_viewer_before_the_start(encoder: Ros2Encoder) -> tuple[dict[int, list[int]], list[str]]:
    """A run whose viewer connects before it starts and subscribes while the first messages go out."""
    from groundmap.methods.tracking._writer import CHANNELS, MAP_TOPIC, POSE_TOPIC

    with LiveView(port=0, channels=CHANNELS) as view, foxglove_client(view.url) as ws:
        client = FoxgloveClient(ws)
        client.wait_for_topics(MAP_TOPIC, "/tf_static", POSE_TOPIC)
        view.publish(MAP_TOPIC, ros_messages.COMPRESSED_IMAGE, 5,
                     encoder.compressed_image(5, "png", np.frombuffer(b"\x89PNG", np.uint8), "map_px"))
        view.publish("/tf_static", ros_messages.TF_MESSAGE, 5, encoder.tf_message(5, [
            ("base_link", "camera_optical_frame", (0.12, 0, 0.3), (0.7071, -0.7071, 0, 0))]))
        for k, topic in enumerate((MAP_TOPIC, "/tf_static", POSE_TOPIC), start=1):
            client.subscribe(topic, k)        # racing the messages above
        _wait_for(lambda: view.watchers(POSE_TOPIC) == 1, "the viewer's subscriptions")
        for stamp in (6, 7, 8):
            view.publish(POSE_TOPIC, ros_messages.POSE_STAMPED, stamp,
                         encoder.pose_stamped(stamp, Pose(0.1 * stamp, 0, 0), "map"))
        return _received(client, {1: 5, 2: 5, 3: 8}), client.statuses


def test_a_viewer_there_before_the_start_meets_no_unknown_channel_in_20_tries_under_cpu_load():
    encoder = Ros2Encoder()
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]   # the planted load
    try:
        runs = [_one_viewer_before_the_start(encoder) for _ in range(20)]
    finally:
        for process in busy:
            process.kill()
            process.wait()
    assert [status for _, statuses in runs for status in statuses] == []
    for got, _ in runs:
        assert got[1] == [5] and got[2] == [5] and got[3] == [6, 7, 8]    # map, /tf_static, every pose


def test_an_older_foxglove_websocket_v1_client_is_refused_and_the_log_names_the_sdk_subprotocol(caplog):
    caplog.set_level(logging.INFO)
    with LiveView(port=0) as view:
        with pytest.raises(InvalidStatus, match="400"):
            with connect(view.url, subprotocols=["foxglove.websocket.v1"], open_timeout=10):
                pass
        _wait_for(lambda: any("handshake failed" in r.getMessage() for r in caplog.records), "the refusal")
    (line,) = [r.getMessage() for r in caplog.records if "handshake failed" in r.getMessage()]
    assert SUBPROTOCOL in line and "foxglove.websocket.v1" in line
