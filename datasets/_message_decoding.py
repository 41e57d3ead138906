"""Turn image and pose messages of any supported type into arrays and poses.

Types are recognised by schema name (docs/sessions.md): ROS 2 messages in CDR are
decoded with the ``rosbags`` type store (the wire format of these standard
types does not depend on who wrote the schema text); Foxglove's schemas in
JSON encoding are decoded from their documented JSON form (bytes as base64).
Every failure of one message raises :class:`MessageError`, so the caller can
skip that message and keep the rest.
"""

from __future__ import annotations

import base64
import contextlib
import json
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Callable

import cv2
import numpy as np

from ._session import Pose, quaternion_to_yaw

IMAGE_SCHEMAS = ("sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/Image",
                 "foxglove.CompressedImage", "foxglove.RawImage")
POSE_SCHEMAS = ("geometry_msgs/msg/PoseStamped", "nav_msgs/msg/Odometry", "foxglove.PoseInFrame")

_MAX_SIDE = 100_000  # pixels; a larger raw image size means a corrupt header


class MessageError(ValueError):
    """One message could not be decoded (corrupt bytes, unsupported encoding)."""


@dataclass(frozen=True)
class DecodedImage:
    stamp_ns: int
    image: np.ndarray
    frame_id: str = ""


@dataclass(frozen=True)
class DecodedPose:
    """A pose message: ``pose`` is its position and yaw as written; ``position`` and ``orientation`` the
    whole 3D pose, which :mod:`datasets._frames` reads by the session's convention."""

    stamp_ns: int
    pose: Pose
    frame_id: str = ""
    position: tuple = (0.0, 0.0, 0.0)
    orientation: tuple = (0.0, 0.0, 0.0, 1.0)


def kind_of(schema_name: str) -> str | None:
    """``"image"``, ``"pose"`` or None for a schema name groundmap does not read."""
    if schema_name in IMAGE_SCHEMAS:
        return "image"
    if schema_name in POSE_SCHEMAS:
        return "pose"
    return None


def unsupported_encoding(schema_name: str, message_encoding: str) -> str | None:
    """Why messages of this schema and encoding cannot be read, or None when they can."""
    if schema_name.startswith("foxglove."):
        if message_encoding == "json":
            return None
        return (f"{schema_name} in {message_encoding!r} encoding is not supported "
                "(groundmap reads Foxglove schemas in JSON encoding and ROS 2 types in CDR)")
    if message_encoding == "cdr":
        return None
    return (f"{schema_name} in {message_encoding!r} encoding is not supported "
            "(groundmap reads ROS 2 types in CDR)")


def decoder_for(schema_name: str, message_encoding: str) -> Callable[[bytes], DecodedImage | DecodedPose]:
    """A function decoding one message's bytes; it raises :class:`MessageError` on bad bytes.

    The caller must check :func:`unsupported_encoding` first.
    """
    if message_encoding == "json":
        parse = _JSON_PARSERS[schema_name]

        def decode_json(data: bytes):
            try:
                obj = json.loads(bytes(data))
                return parse(obj)
            except MessageError:
                raise
            except Exception as exc:  # noqa: BLE001 - any malformed JSON is one bad message
                raise MessageError(f"bad {schema_name} JSON ({type(exc).__name__}: {exc})") from exc

        return decode_json
    parse = _CDR_PARSERS[schema_name]

    def decode_cdr(data: bytes):
        try:
            msg = typestore().deserialize_cdr(bytes(data), schema_name)
        except Exception as exc:  # noqa: BLE001 - rosbags raises several types on bad bytes
            raise MessageError(f"bad {schema_name} CDR ({type(exc).__name__}: {exc})") from exc
        try:
            return parse(msg)
        except MessageError:
            raise
        except Exception as exc:  # noqa: BLE001
            raise MessageError(f"bad {schema_name} fields ({type(exc).__name__}: {exc})") from exc

    return decode_cdr


@lru_cache(maxsize=1)
def typestore():
    """The ``rosbags`` type store of the standard ROS 2 messages (built once; it takes ~50 ms)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.LATEST)


# ---------------------------------------------------------------- images

def decode_compressed(data: bytes | np.ndarray) -> np.ndarray:
    """Decode JPEG/PNG bytes to uint8 gray or BGR; raise :class:`MessageError` if corrupt."""
    buf = np.frombuffer(data, np.uint8) if not isinstance(data, np.ndarray) else data.astype(np.uint8, copy=False)
    if buf.size == 0:
        raise MessageError("empty image data")
    if buf[:2].tobytes() == b"\xff\xd8" and not _has_jpeg_end(buf):
        # libjpeg decodes a cut-off JPEG into a part-grey picture; that is no picture of the floor.
        raise MessageError("JPEG is cut short (no end-of-image marker)")
    try:
        with _opencv_quiet():
            image = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:
        raise MessageError(f"image does not decode ({exc.err})") from exc
    if image is None:
        raise MessageError("image data does not decode (not a JPEG/PNG, or corrupt)")
    return to_uint8_bgr(image)


@contextlib.contextmanager
def _opencv_quiet():
    """Silence OpenCV's own complaints about a corrupt image: the caller reports it once, clearly."""
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        yield
    finally:
        cv2.utils.logging.setLogLevel(level)


def _has_jpeg_end(buf: np.ndarray) -> bool:
    tail = buf[-64:].tobytes().rstrip(b"\x00")
    return tail.endswith(b"\xff\xd9")


def to_uint8_bgr(image: np.ndarray) -> np.ndarray:
    """An OpenCV-decoded image as the session contract wants it: uint8 gray or BGR (16-bit keeps its high byte)."""
    if image.dtype == np.uint16:
        image = (image >> 8).astype(np.uint8)
    elif image.dtype != np.uint8:
        raise MessageError(f"unsupported pixel type {image.dtype}")
    if image.ndim == 3 and image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    elif image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    return np.ascontiguousarray(image)


# encoding -> (channels, bytes per channel, OpenCV conversion to BGR or None)
_RAW_ENCODINGS = {
    "mono8": (1, 1, None), "8uc1": (1, 1, None),
    "mono16": (1, 2, None), "16uc1": (1, 2, None),
    "bgr8": (3, 1, None), "8uc3": (3, 1, None),
    "rgb8": (3, 1, cv2.COLOR_RGB2BGR),
    "bgra8": (4, 1, cv2.COLOR_BGRA2BGR), "8uc4": (4, 1, cv2.COLOR_BGRA2BGR),
    "rgba8": (4, 1, cv2.COLOR_RGBA2BGR),
}


def decode_raw(data, width: int, height: int, encoding: str, step: int,
               bigendian: bool = False) -> np.ndarray:
    """Decode an uncompressed image (ROS ``sensor_msgs/Image`` or ``foxglove.RawImage``).

    Supports mono8, mono16, bgr8, rgb8, bgra8, rgba8 and their ``8UC*``/``16UC1``
    aliases; 16-bit images keep their high byte.
    """
    key = encoding.lower()
    if key not in _RAW_ENCODINGS:
        raise MessageError(f"unsupported raw image encoding {encoding!r} "
                           f"(supported: {', '.join(sorted(_RAW_ENCODINGS))})")
    channels, depth, conversion = _RAW_ENCODINGS[key]
    if not (0 < width <= _MAX_SIDE and 0 < height <= _MAX_SIDE):
        raise MessageError(f"implausible image size {width}×{height}")
    row = width * channels * depth
    step = step or row
    buf = np.frombuffer(data, np.uint8) if not isinstance(data, np.ndarray) else data.astype(np.uint8, copy=False)
    if step < row or buf.size < step * (height - 1) + row:
        raise MessageError(f"raw image data too short: {buf.size} bytes for {width}×{height} {encoding} "
                           f"(step {step})")
    rows = np.lib.stride_tricks.as_strided(buf, shape=(height, row), strides=(step, 1))
    if depth == 2:
        pixels = rows.copy().view(">u2" if bigendian else "<u2").astype(np.uint16)
    else:
        pixels = rows.copy()
    image = pixels.reshape(height, width, channels) if channels > 1 else pixels.reshape(height, width)
    image = to_uint8_bgr(image)
    return cv2.cvtColor(image, conversion) if conversion is not None else image


# ---------------------------------------------------------------- field access

def _ros_stamp(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _json_stamp(obj: dict) -> int:
    stamp = obj.get("timestamp") or {}
    return int(stamp.get("sec", 0)) * 1_000_000_000 + int(stamp.get("nsec", 0))


def _pose_from(stamp_ns: int, frame_id: str, position_xyz, quaternion_xyzw) -> DecodedPose:
    position = tuple(float(v) for v in position_xyz)
    orientation = tuple(float(q) for q in quaternion_xyzw)
    yaw = quaternion_to_yaw(*orientation)
    if not all(np.isfinite((*position, *orientation, yaw))):
        raise MessageError(f"pose is not finite ({position}, {orientation})")
    return DecodedPose(stamp_ns, Pose(position[0], position[1], yaw), str(frame_id), position, orientation)


def _ros_pose(header, pose) -> DecodedPose:
    p, q = pose.position, pose.orientation
    return _pose_from(_ros_stamp(header), header.frame_id, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))


def _json_pose(obj: dict) -> DecodedPose:
    pose = obj.get("pose", {})
    p, q = pose.get("position", {}), pose.get("orientation", {})
    return _pose_from(_json_stamp(obj), obj.get("frame_id", ""), (p.get("x", 0.0), p.get("y", 0.0), p.get("z", 0.0)),
                      (q.get("x", 0.0), q.get("y", 0.0), q.get("z", 0.0), q.get("w", 1.0)))


def _b64(obj: dict) -> bytes:
    return base64.b64decode(obj.get("data", ""), validate=True)


_CDR_PARSERS: dict[str, Callable[[Any], DecodedImage | DecodedPose]] = {
    "sensor_msgs/msg/CompressedImage": lambda m: DecodedImage(_ros_stamp(m.header), decode_compressed(m.data),
                                                              m.header.frame_id),
    "sensor_msgs/msg/Image": lambda m: DecodedImage(
        _ros_stamp(m.header),
        decode_raw(m.data, int(m.width), int(m.height), m.encoding, int(m.step), bool(m.is_bigendian)),
        m.header.frame_id),
    "geometry_msgs/msg/PoseStamped": lambda m: _ros_pose(m.header, m.pose),
    "nav_msgs/msg/Odometry": lambda m: _ros_pose(m.header, m.pose.pose),
}

_JSON_PARSERS: dict[str, Callable[[dict], DecodedImage | DecodedPose]] = {
    "foxglove.CompressedImage": lambda o: DecodedImage(_json_stamp(o), decode_compressed(_b64(o)),
                                                       str(o.get("frame_id", ""))),
    "foxglove.RawImage": lambda o: DecodedImage(
        _json_stamp(o),
        decode_raw(_b64(o), int(o["width"]), int(o["height"]), str(o["encoding"]), int(o.get("step", 0))),
        str(o.get("frame_id", ""))),
    "foxglove.PoseInFrame": _json_pose,
}
