"""Session types: frames with poses and a scale, as recorded by a robot.

Pose convention (binding; docs/sessions.md): floor frame ``floor`` in metres. With
yaw 0 the image's column axis (u, right) is floor +x and the row axis (v, down)
is floor +y. A pose is the floor position of the image centre and the yaw of
the image axes.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import UserError, cut_short


@dataclass(frozen=True)
class Pose:
    """Floor position of the image centre (metres) and yaw of the image axes (radians)."""

    x_m: float
    y_m: float
    yaw: float = 0.0


@dataclass
class Frame:
    """One picture of the floor.

    Attributes
    ----------
    index : int
        0-based position of the frame in its session (file order).
    stamp_ns : int
        Header stamp in nanoseconds.
    image : numpy.ndarray
        uint8, H×W (gray) or H×W×3 (BGR, as decoded by OpenCV).
    pose : Pose or None
        Recorded pose (nominal/odometry for a survey, truth for queries).
    """

    index: int
    stamp_ns: int
    image: np.ndarray
    pose: Pose | None = None


@dataclass
class Session:
    """A recorded sequence of frames.

    Attributes
    ----------
    frames : list of Frame
    mm_per_px : float or None
        Ground sampling distance; None when the file does not say (give it on
        the command line).
    role : str
        ``"survey"``, ``"queries"`` or ``""`` when unknown.
    meta : dict
        The ``groundmap`` metadata record: ``floor``, ``seed``, ``plan`` (a
        :class:`datasets._plan.SurveyPlan` as dict) and anything else.
    """

    frames: list[Frame]
    mm_per_px: float | None = None
    role: str = ""
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.frames)

    def poses_array(self) -> np.ndarray:
        """Return an (N, 3) array of ``x_m, y_m, yaw``; NaN rows for frames without pose."""
        out = np.full((len(self.frames), 3), np.nan)
        for i, frame in enumerate(self.frames):
            if frame.pose is not None:
                out[i] = (frame.pose.x_m, frame.pose.y_m, frame.pose.yaw)
        return out

    def true_poses(self) -> np.ndarray | None:
        """The (N, 3) ``x_m, y_m, yaw`` where the frames really were, from the metadata ``true_poses`` a
        synthetic session carries (yaw 0 when only positions are given), or None without them."""
        raw = self.meta.get("true_poses")
        if raw is None or (isinstance(raw, str) and not raw.strip()):
            return None
        try:
            poses = np.asarray(json.loads(raw) if isinstance(raw, str) else raw, float)
        except (ValueError, TypeError) as exc:
            raise UserError(f"survey metadata true_poses: not a list of [x, y, yaw] ({exc})") from exc
        if poses.ndim == 2 and len(poses) > len(self):
            raise UserError(cut_short("the survey", len(self), len(poses)))
        if poses.ndim != 2 or poses.shape[1] not in (2, 3) or len(poses) != len(self):
            raise UserError(f"survey metadata true_poses: expected {len(self)} rows of [x, y, yaw], "
                            f"got shape {poses.shape}")
        return poses if poses.shape[1] == 3 else np.column_stack([poses, np.zeros(len(poses))])


def pixel_to_floor(pose: Pose, u: float, v: float, width: int, height: int,
                   mm_per_px: float) -> tuple[float, float]:
    """Floor position (m) of pixel ``(u, v)`` of a W×H image taken at ``pose``.

    Implements the pose convention above,
    ``x = px + s(cosθ(u − (W−1)/2) − sinθ(v − (H−1)/2))`` and likewise for y.
    """
    s = mm_per_px / 1000.0
    du, dv = u - (width - 1) / 2.0, v - (height - 1) / 2.0
    c, sn = math.cos(pose.yaw), math.sin(pose.yaw)
    return pose.x_m + s * (c * du - sn * dv), pose.y_m + s * (sn * du + c * dv)


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion ``(x, y, z, w)`` of a rotation by ``yaw`` about +z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about +z) of a quaternion ``(x, y, z, w)``."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def check_survey(session: "Session", name: str = "survey") -> None:
    """Refuse a session recorded for another role where a survey is needed.

    A query session (or the off-map queries, or a track's poses) is not laid
    out column by column; mosaicing it would fail on its plan or, worse, make
    a map of the wrong thing. Sessions of unknown role (bags from other
    tools) pass.

    Raises
    ------
    UserError
        Naming ``name`` (the file, when known) and the session's role.
    """
    if session.meta.get("offmap"):
        raise UserError(f"{name}: is an off-map query session (role {session.role!r}, meta offmap), not a survey; "
                        "build the map from the survey recorded with it (survey.mcap)")
    if session.role not in ("", "survey"):
        raise UserError(f"{name}: is a {session.role!r} session, not a survey; build the map from the survey "
                        "recorded with it (survey.mcap)")
