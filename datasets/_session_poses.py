"""A bag's pose messages as the camera's image-floor poses at each picture's stamp.

Which reading a bag gets (:func:`reading_of`): a session groundmap recorded
says so in its metadata (``frames``); one recorded before the REP 103
reading (a ``groundmap`` record without ``frames``), and any bag whose poses
are in frame ``floor``, holds camera poses in the image floor and is read as
it stands. Every other bag is a robot's (REP 103): a pose whose orientation
looks down is the camera's optical frame, one standing up is ``base_link``'s,
carried to the camera by the mount (``base_link → camera`` from
``/tf_static``, or ``--camera-extrinsics``). Poses are interpolated in SE(2)
at each picture's stamp (:class:`PoseTrack`).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from ..errors import UserError
from ._bag_discovery import TF_SCHEMA, TF_STATIC_TOPIC
from ._frames import (
    BASE_FRAME,
    FLOOR_FRAME,
    MAX_TILT_DEG,
    READING_FLOOR,
    READING_REP103,
    Mount,
    base_to_floor,
    camera_to_floor,
    compose,
    quaternion_matrix,
    se2_between,
    se2_times,
)
from ._message_decoding import DecodedPose, MessageError, typestore
from ._session import Pose

#: Pictures further than this from both odometry neighbours' span get no pose (milliseconds).
DEFAULT_MAX_POSE_GAP_MS = 250.0


def reading_of(metadata: dict[str, str] | None, first: DecodedPose | None) -> tuple[str, str]:
    """The reading of a bag's poses and why, from its ``groundmap`` record and its first pose message."""
    stated = (metadata or {}).get("frames", "").strip('"')      # the record keeps strings as JSON text
    if stated in (READING_FLOOR, READING_REP103):
        return stated, "as its groundmap record says"
    if metadata is not None:
        return READING_FLOOR, "recorded by groundmap before the REP 103 reading"
    if first is not None and first.frame_id == FLOOR_FRAME:
        return READING_FLOOR, f"its poses are in frame {FLOOR_FRAME!r}"
    return READING_REP103, "a robot's bag (REP 103)"


def to_floor(decoded: DecodedPose, reading: str, mount: Mount) -> Pose:
    """One pose message as the camera's image-floor pose.

    Raises
    ------
    MessageError
        A REP 103 pose neither looking down (a camera) nor standing up (a body).
    """
    if reading == READING_FLOOR:
        return decoded.pose
    if not any(decoded.orientation):
        raise MessageError("the quaternion is zero")
    up = quaternion_matrix(decoded.orientation)[2, 2]
    limit = math.cos(math.radians(MAX_TILT_DEG))
    if up < -limit:
        return camera_to_floor(decoded.position, decoded.orientation)
    if up > limit:
        return base_to_floor(decoded.pose, mount)
    raise MessageError(f"its z axis is {math.degrees(math.acos(max(-1.0, min(1.0, up)))):.0f}° from vertical: "
                       "neither a camera looking down nor a robot standing on the floor")


def standing(decoded: DecodedPose) -> bool:
    """Whether a REP 103 pose is a body's (z up), not a camera's (looking down)."""
    return any(decoded.orientation) and quaternion_matrix(decoded.orientation)[2, 2] > 0


def _transforms(bag) -> dict[str, tuple[str, tuple, tuple]]:
    """``child → (parent, translation, rotation)`` of every transform on ``/tf_static``."""
    info = bag.topics.get(TF_STATIC_TOPIC)
    if info is None or info.schema_name != TF_SCHEMA:
        return {}
    out = {}
    for message in (m for m in bag.messages if m.topic == TF_STATIC_TOPIC):
        try:
            decoded = typestore().deserialize_cdr(bytes(message.data), TF_SCHEMA)
        except Exception:  # noqa: BLE001 - a damaged /tf_static message is skipped; the mount falls back
            continue
        for tf in decoded.transforms:
            t, q = tf.transform.translation, tf.transform.rotation
            out[tf.child_frame_id] = (tf.header.frame_id, (t.x, t.y, t.z), (q.x, q.y, q.z, q.w))
    return out


def mount_from_bag(bag, camera_frame: str, *, base_frame: str = BASE_FRAME) -> Mount | None:
    """``base_frame → camera_frame`` composed along ``/tf_static`` (the only optical frame under
    ``base_frame`` when the pictures name none), or None when the bag does not hold it."""
    transforms = _transforms(bag)
    if camera_frame not in transforms:
        optical = [child for child in transforms if child.endswith("optical_frame")]
        if len(optical) != 1:
            return None
        camera_frame = optical[0]
    t, q, frame = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), camera_frame
    for _ in range(len(transforms)):
        if frame == base_frame:
            return Mount(t, q, f"{TF_STATIC_TOPIC}: {base_frame} -> {camera_frame}")
        if frame not in transforms:
            return None
        parent, pt, pq = transforms[frame]
        t, q = compose(pt, pq, t, q)
        frame = parent
    return Mount(t, q, f"{TF_STATIC_TOPIC}: {base_frame} -> {camera_frame}") if frame == base_frame else None


@dataclass
class Misses:
    """Pictures left without a pose: before or after the poses' span, or in a gap."""

    outside: int = 0
    in_gap: int = 0

    def __bool__(self) -> bool:
        return bool(self.outside or self.in_gap)

    def describe(self, topic: str, max_gap_ns: int) -> str:
        parts = []
        if self.outside:
            parts.append(f"{self.outside} outside its time span")
        if self.in_gap:
            parts.append(f"{self.in_gap} in gaps over {max_gap_ns / 1e6:g} ms (--max-pose-gap-ms)")
        return f"{self.outside + self.in_gap} image(s) have no pose on {topic} ({', '.join(parts)})"


class PoseTrack:
    """Poses at any stamp: SE(2) interpolation between the two neighbouring samples.

    Parameters
    ----------
    samples : list of (int, Pose)
        ``(stamp_ns, pose)``, any order.
    max_gap_ns : int
        Neighbours further apart than this give no pose between them.
    """

    def __init__(self, samples, max_gap_ns: int):
        ordered = sorted(samples, key=lambda sp: sp[0])
        self._stamps = [s for s, _ in ordered]
        self._poses = [p for _, p in ordered]
        self.max_gap_ns = int(max_gap_ns)
        self.misses = Misses()

    def at(self, stamp: int) -> Pose | None:
        """The pose at ``stamp`` (a sample's own when the stamps agree), or None (counted in :attr:`misses`)."""
        i = bisect.bisect_left(self._stamps, stamp)
        if i < len(self._stamps) and self._stamps[i] == stamp:
            return self._poses[i]
        if i == 0 or i == len(self._stamps):
            self.misses.outside += 1
            return None
        t0, t1 = self._stamps[i - 1], self._stamps[i]
        if t1 - t0 > self.max_gap_ns:
            self.misses.in_gap += 1
            return None
        return interpolate(self._poses[i - 1], self._poses[i], (stamp - t0) / (t1 - t0))


def interpolate(a: Pose, b: Pose, f: float) -> Pose:
    """The pose a share ``f`` of the way from ``a`` to ``b`` along SE(2)'s geodesic (a constant twist)."""
    d = se2_between(a, b)
    theta = d.yaw
    if abs(theta) < 1e-9:
        return se2_times(a, Pose(f * d.x_m, f * d.y_m, 0.0))
    # the twist (vx, vy) of the relative motion, then the motion after a share f of it
    half = theta / 2.0
    cot = half / math.tan(half)
    vx, vy = cot * d.x_m + half * d.y_m, -half * d.x_m + cot * d.y_m
    t = f * theta
    s, c = math.sin(t), math.cos(t)
    x = (s * vx - (1.0 - c) * vy) / theta
    y = ((1.0 - c) * vx + s * vy) / theta
    return se2_times(a, Pose(x, y, t))


def max_gap_ns(max_gap_ms: float | None) -> int:
    """``--max-pose-gap-ms`` as nanoseconds (the default when None).

    Raises
    ------
    UserError
        Not a positive number.
    """
    value = DEFAULT_MAX_POSE_GAP_MS if max_gap_ms is None else float(max_gap_ms)
    if not (math.isfinite(value) and value > 0):
        raise UserError(f"--max-pose-gap-ms {max_gap_ms}: must be a positive number of milliseconds")
    return int(round(value * 1e6))
