"""Helpers for the session tests: planted sessions and bags of any message type."""

from __future__ import annotations

import base64
import json
import math

import cv2
import numpy as np
from mcap.writer import CompressionType, Writer

from groundmap.datasets import Frame, Pose, Session, SurveyPlan
from groundmap.datasets._message_decoding import typestore
from groundmap.datasets._ros_messages import DEFINITIONS
from groundmap.datasets._session import yaw_to_quaternion

T0 = 1_700_000_000_000_000_000  # a plausible wall-clock start, ns
STEP = 100_000_000  # 10 frames per second


def texture(rng: np.random.Generator, height: int = 240, width: int = 320, gray: bool = False) -> np.ndarray:
    """A floor-like random texture (blurred noise), uint8 BGR or gray."""
    shape = (height, width) if gray else (height, width, 3)
    noise = rng.integers(0, 256, shape).astype(np.uint8)
    return cv2.GaussianBlur(noise, (0, 0), 1.5)


def planted_session(n: int = 6, *, seed: int = 0, gray: bool = False, height: int = 48, width: int = 64,
                    role: str = "survey") -> Session:
    """A session with distinct images, planted poses (non-zero yaw) and increasing stamps."""
    rng = np.random.default_rng(seed)
    plan = SurveyPlan(columns=2, stops=max(1, (n + 1) // 2))
    frames = []
    for k in range(n):
        nominal = plan.nominal_pose(k)
        pose = Pose(nominal.x_m + 0.001 * k, nominal.y_m - 0.002 * k, math.radians(-20 + 7 * k))
        frames.append(Frame(k, T0 + k * STEP, texture(rng, height, width, gray), pose))
    return Session(frames, 1.25, role, {"floor": "parquet", "seed": seed, "plan": plan.to_dict(), "day": 2})


# ---------------------------------------------------------------- arbitrary bags

def _t(stamp_ns: int, frame_id: str = "floor"):
    """A header; frame ``floor``: these bags' poses are camera poses in the image floor (docs/sessions.md)."""
    types = typestore().types
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    return types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec),
                                        frame_id=frame_id)


def cdr(type_name: str, msg) -> bytes:
    return bytes(typestore().serialize_cdr(msg, type_name))


def ros_compressed_image(stamp_ns: int, data: bytes, fmt: str = "jpeg"):
    t = typestore().types["sensor_msgs/msg/CompressedImage"]
    return t(header=_t(stamp_ns), format=fmt, data=np.frombuffer(data, np.uint8))


def ros_raw_image(stamp_ns: int, pixels: np.ndarray, encoding: str, *, bigendian: bool = False):
    """``sensor_msgs/msg/Image`` of ``pixels`` (already in the channel order ``encoding`` names)."""
    t = typestore().types["sensor_msgs/msg/Image"]
    height, width = pixels.shape[:2]
    if pixels.dtype == np.uint16:
        pixels = pixels.astype(">u2" if bigendian else "<u2")
    raw = np.ascontiguousarray(pixels).view(np.uint8).reshape(height, -1)
    step = raw.shape[1] + 3  # padded rows, as some drivers do
    padded = np.zeros((height, step), np.uint8)
    padded[:, :raw.shape[1]] = raw
    return t(header=_t(stamp_ns), height=height, width=width, encoding=encoding, is_bigendian=int(bigendian),
             step=step, data=padded.reshape(-1))


def _ros_pose(pose: Pose):
    types = typestore().types
    qx, qy, qz, qw = yaw_to_quaternion(pose.yaw)
    return types["geometry_msgs/msg/Pose"](
        position=types["geometry_msgs/msg/Point"](x=pose.x_m, y=pose.y_m, z=0.33),
        orientation=types["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))


def ros_pose_stamped(stamp_ns: int, pose: Pose):
    return typestore().types["geometry_msgs/msg/PoseStamped"](header=_t(stamp_ns), pose=_ros_pose(pose))


def ros_odometry(stamp_ns: int, pose: Pose):
    types = typestore().types
    zeros = np.zeros(36)
    twist = types["geometry_msgs/msg/Twist"](linear=types["geometry_msgs/msg/Vector3"](x=0, y=0, z=0),
                                              angular=types["geometry_msgs/msg/Vector3"](x=0, y=0, z=0))
    return types["nav_msgs/msg/Odometry"](
        header=_t(stamp_ns), child_frame_id="base_link",
        pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=_ros_pose(pose), covariance=zeros),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=zeros))


def foxglove_json(schema: str, stamp_ns: int, **fields) -> bytes:
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    obj = {"timestamp": {"sec": sec, "nsec": nsec}, "frame_id": "floor", **fields}
    if "data" in obj:
        obj["data"] = base64.b64encode(obj["data"]).decode()
    return json.dumps(obj).encode()


def foxglove_pose(pose: Pose) -> dict:
    qx, qy, qz, qw = yaw_to_quaternion(pose.yaw)
    return {"position": {"x": pose.x_m, "y": pose.y_m, "z": 0.0},
            "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}


def write_bag(path, topics: dict[str, str], messages: list[tuple[str, int, bytes]], *,
              metadata: dict[str, str] | None = None, chunk_size: int = 1 << 20, finish: bool = True,
              profile: str = "ros2") -> None:
    """Write an MCAP with the given ``{topic: schema name}`` channels and ``(topic, log_time, data)`` messages.

    ROS 2 type names get their ``ros2msg`` schema and CDR encoding; ``foxglove.*``
    names a JSON schema and JSON encoding; anything else an empty schema in CDR.
    """
    f = open(path, "wb")
    writer = Writer(f, chunk_size=chunk_size, compression=CompressionType.ZSTD)
    writer.start(profile=profile, library="test")
    if metadata is not None:
        writer.add_metadata("groundmap", metadata)
    channels = {}
    for topic, schema in topics.items():
        if schema.startswith("foxglove."):
            sid = writer.register_schema(schema, "jsonschema", b"{}")
            channels[topic] = writer.register_channel(topic, "json", sid)
        else:
            data = DEFINITIONS.get(schema, "int32 x\n").encode()
            sid = writer.register_schema(schema, "ros2msg", data)
            channels[topic] = writer.register_channel(topic, "cdr", sid)
    for seq, (topic, log_time, data) in enumerate(messages):
        writer.add_message(channels[topic], log_time, data, log_time, seq)
    if finish:
        writer.finish()
    else:
        writer.flush()
    f.close()


def jpeg(image: np.ndarray) -> bytes:
    return cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 95])[1].tobytes()


# ---------------------------------------------------------------- a planted floor to track on

class PlantedFloor:
    """A random floor texture, a 2 × 3 survey cut from it at exact plan positions, and query frames.

    Frames are ``FRAME`` (120×160) px at 2.5 mm/px, so the plan's 280 / 140 mm
    steps are 112 / 56 px. Positions are image centres in texture pixels;
    :meth:`to_map` carries them into the map built from :attr:`survey`
    through survey frame 0, whose placement the mosaic fixes.
    """

    FRAME = (120, 160)
    MM_PER_PX = 2.5
    MARGIN = 20

    def __init__(self, seed: int = 0):
        self.plan = SurveyPlan(columns=2, stops=3)
        h, w = self.FRAME
        col_px = self.plan.column_step_mm / self.MM_PER_PX
        stop_px = self.plan.stop_step_mm / self.MM_PER_PX
        size = (int(2 * self.MARGIN + h + 2 * stop_px), int(2 * self.MARGIN + w + col_px))
        self.texture = texture(np.random.default_rng(seed), *size, gray=True)
        self.origin = (self.MARGIN + (w - 1) / 2, self.MARGIN + (h - 1) / 2)   # centre of survey frame 0
        frames = []
        for k in range(len(self.plan)):
            col, stop = self.plan.grid_position(k)
            centre = (self.origin[0] + col * col_px, self.origin[1] + stop * stop_px)
            frames.append(Frame(k, T0 + k * STEP, self.cut(centre), self.pose(centre)))
        self.survey = Session(frames, self.MM_PER_PX, "survey", {"plan": self.plan.to_dict()})
        # Centres whose frame lies inside the area the survey covers.
        self.x_range = (self.MARGIN + (w - 1) / 2, self.MARGIN + col_px + (w - 1) / 2)
        self.y_range = (self.MARGIN + (h - 1) / 2, self.MARGIN + 2 * stop_px + (h - 1) / 2)

    def cut(self, centre) -> np.ndarray:
        """The frame centred on ``centre`` (texture px; centres are whole numbers + 0.5 here)."""
        h, w = self.FRAME
        x0, y0 = int(round(centre[0] - (w - 1) / 2)), int(round(centre[1] - (h - 1) / 2))
        assert 0 <= x0 and 0 <= y0 and x0 + w <= self.texture.shape[1] and y0 + h <= self.texture.shape[0]
        return self.texture[y0:y0 + h, x0:x0 + w].copy()

    def pose(self, centre) -> Pose:
        """Floor pose of a frame centred on ``centre``: floor +x, +y = texture columns, rows."""
        s = self.MM_PER_PX / 1000.0
        return Pose((centre[0] - self.origin[0]) * s, (centre[1] - self.origin[1]) * s, 0.0)

    def to_map(self, gmap, centre) -> tuple[float, float]:
        """Map pixels of a texture position, through survey frame 0's placement."""
        return (centre[0] - self.origin[0] + gmap.placements[0, 0],
                centre[1] - self.origin[1] + gmap.placements[0, 1])

    def path(self, centres) -> list[Frame]:
        """Query frames at ``centres`` (texture px), stamped ``STEP`` apart, with their true poses."""
        return [Frame(k, T0 + k * STEP, self.cut(c), self.pose(c)) for k, c in enumerate(centres)]
