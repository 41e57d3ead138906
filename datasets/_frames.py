"""Every sign between groundmap's floor poses and a robot's frames (ROS REP 103 / 105), in one module.

groundmap's methods work in the *image floor* (the frame ``floor`` of sessions
recorded before the REP 103 reading): metres, x along the image's columns and
y along its rows (z into the floor); a pose is the image centre and the yaw
of its column axis. A robot works in REP 105's ``map`` and ``odom``: z up,
yaw counter-clockwise seen from above; ``base_link`` is x forward, y left;
the camera is ``camera_optical_frame`` (x = image right, y = image down, z
along the view, so into the floor for a downward camera).

A downward camera's picture is the floor seen from above, and seen from
above the image axes are a mirror of (x, y): a point (x, y) of ``map`` is
(x, −y) of the image floor, and a picture whose top faces heading θ in
``map`` has yaw π/2 − θ in the image floor. Nothing else in groundmap flips
a sign; the test plants a robot motion and reads it back in every output.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import UserError
from ._session import Pose, yaw_to_quaternion

MAP_FRAME = "map"
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
CAMERA_FRAME = "camera_optical_frame"
#: Sessions recorded before the REP 103 reading: camera poses in the image floor.
FLOOR_FRAME = "floor"
#: Map pixels (not metres) go on a frame of their own (REP 105's frames are metric).
PIXEL_FRAME = "map_px"
#: The two readings of a session's poses (``info`` names the one a session gets).
READING_FLOOR, READING_REP103 = "floor", "rep103"

_HALF = math.sqrt(0.5)
#: ``base_link → camera_optical_frame`` rotation of a camera looking straight down with the image's
#: top towards the robot's front, (qx, qy, qz, qw).
FACING_FORWARD = (_HALF, -_HALF, 0.0, 0.0)
#: A camera (or body) tilted further than this from looking straight down (or standing up) is refused.
MAX_TILT_DEG = 30.0
#: z, roll and pitch variances of a pose on a flat floor (m², rad², rad²): 1 mm and 0.5°, not exactly 0.
OUT_OF_PLANE_VARIANCES = (1e-6, math.radians(0.5) ** 2, math.radians(0.5) ** 2)


def quaternion_matrix(q) -> np.ndarray:
    """Rotation matrix of a quaternion ``(x, y, z, w)`` (normalised first)."""
    x, y, z, w = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def quaternion_product(a, b) -> tuple:
    """Hamilton product ``a·b`` of two ``(x, y, z, w)`` quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


@dataclass(frozen=True)
class Mount:
    """``base_link → camera_optical_frame``: where the camera sits on the robot and how it is turned.

    Attributes
    ----------
    translation : tuple of float
        The camera's optical centre in ``base_link`` (metres).
    rotation : tuple of float
        ``(qx, qy, qz, qw)`` of the camera's optical frame in ``base_link``.
    source : str
        Where it came from (``/tf_static``, ``--camera-extrinsics`` or the default), for messages.
    """

    translation: tuple = (0.0, 0.0, 0.33)
    rotation: tuple = FACING_FORWARD
    source: str = "default: straight down over base_link, image top forward"

    def top_yaw(self) -> float:
        """Heading of the image's top in ``base_link`` (0 when it faces the robot's front)."""
        top = -quaternion_matrix(self.rotation)[:, 1]
        return math.atan2(top[1], top[0])

    def describe(self) -> str:
        x, y, z = self.translation
        return (f"camera at ({x:.3f}, {y:.3f}, {z:.3f}) m in {BASE_FRAME}, image top at "
                f"{math.degrees(self.top_yaw()):.1f}° ({self.source})")


def parse_mount(text: str, *, option: str = "--camera-extrinsics") -> Mount:
    """A mount from ``"x y z qx qy qz qw"`` (spaces or commas), as ``static_transform_publisher`` takes it.

    Raises
    ------
    UserError
        Not seven finite numbers, a zero quaternion, or a camera not looking down.
    """
    try:
        values = [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        values = []
    if len(values) != 7 or not all(math.isfinite(v) for v in values):
        raise UserError(f"{option} {text!r}: give seven numbers 'x y z qx qy qz qw' (base_link -> the camera's "
                        f"optical frame, metres), e.g. '0.12 0 0.3 {_HALF:.4f} {-_HALF:.4f} 0 0'")
    rotation = tuple(values[3:])
    if math.fsum(v * v for v in rotation) < 1e-12:
        raise UserError(f"{option} {text!r}: the quaternion is zero")
    mount = Mount(tuple(values[:3]), rotation, option)
    check_looking_down(mount.rotation, what=f"{option} {text!r}")
    return mount


def check_looking_down(rotation, *, what: str) -> None:
    """Refuse an optical frame whose view (its z) is not within :data:`MAX_TILT_DEG` of straight down."""
    view_z = quaternion_matrix(rotation)[2, 2]
    if view_z > -math.cos(math.radians(MAX_TILT_DEG)):
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, -view_z))))
        raise UserError(f"{what}: the camera's view is {tilt:.0f}° from straight down; groundmap needs a "
                        f"downward camera (within {MAX_TILT_DEG:g}°) in the optical convention (z along the view)")


def compose(t1, q1, t2, q2) -> tuple[tuple, tuple]:
    """The transform ``T1·T2`` of two (translation, quaternion) pairs."""
    moved = quaternion_matrix(q1) @ np.asarray(t2, float)
    return tuple(float(a + b) for a, b in zip(t1, moved)), quaternion_product(q1, q2)


def camera_to_floor(translation, rotation) -> Pose:
    """A camera's optical-frame pose in a z-up world (``map`` or ``odom``) as an image-floor pose.

    Raises
    ------
    ValueError
        When the camera does not look down (within :data:`MAX_TILT_DEG`).
    """
    r = quaternion_matrix(rotation)
    if r[2, 2] > -math.cos(math.radians(MAX_TILT_DEG)):
        raise ValueError("the camera does not look down")
    top = -r[:, 1]
    heading = math.atan2(top[1], top[0])
    return Pose(float(translation[0]), -float(translation[1]), math.remainder(math.pi / 2 - heading, math.tau))


def base_to_floor(pose: Pose, mount: Mount) -> Pose:
    """``base_link``'s pose in a z-up world (x, y, yaw) to the camera's image-floor pose, by the mount."""
    t, q = compose((pose.x_m, pose.y_m, 0.0), yaw_to_quaternion(pose.yaw), mount.translation, mount.rotation)
    return camera_to_floor(t, q)


def floor_to_map(pose: Pose) -> Pose:
    """An image-floor pose as the camera's position in ``map`` and the heading of the image's top."""
    return Pose(pose.x_m, -pose.y_m, math.remainder(math.pi / 2 - pose.yaw, math.tau))


def floor_turn_to_map(rate: float) -> float:
    """A turn rate of the image floor's yaw as REP 103's (counter-clockwise seen from above): the mirror's sign."""
    return -rate


def floor_to_base(pose: Pose, mount: Mount) -> Pose:
    """The camera's image-floor pose back to ``base_link``'s pose in ``map`` (x, y, yaw), by the mount."""
    camera = floor_to_map(pose)
    yaw = camera.yaw - mount.top_yaw()
    c, s = math.cos(yaw), math.sin(yaw)
    lx, ly = mount.translation[0], mount.translation[1]
    return Pose(camera.x_m - (c * lx - s * ly), camera.y_m - (s * lx + c * ly), math.remainder(yaw, math.tau))


def camera_rotation(heading: float) -> tuple:
    """Quaternion of a downward camera's optical frame in ``map`` whose image top faces ``heading``."""
    return quaternion_product(yaw_to_quaternion(heading), FACING_FORWARD)


def se2_between(parent: Pose, child: Pose) -> Pose:
    """``parent⁻¹ · child`` of two planar poses: ``child`` seen from ``parent``."""
    c, s = math.cos(parent.yaw), math.sin(parent.yaw)
    dx, dy = child.x_m - parent.x_m, child.y_m - parent.y_m
    return Pose(c * dx + s * dy, -s * dx + c * dy, math.remainder(child.yaw - parent.yaw, math.tau))


def se2_times(a: Pose, b: Pose) -> Pose:
    """``a · b`` of two planar poses."""
    c, s = math.cos(a.yaw), math.sin(a.yaw)
    return Pose(a.x_m + c * b.x_m - s * b.y_m, a.y_m + s * b.x_m + c * b.y_m, math.remainder(a.yaw + b.yaw, math.tau))


def map_to_odom(base_in_map: Pose, base_in_odom: Pose) -> Pose:
    """REP 105's ``map → odom``: where odometry's origin lies on the map, ``T_map_base · T_odom_base⁻¹``."""
    inverse = se2_between(base_in_odom, Pose(0.0, 0.0, 0.0))
    return se2_times(base_in_map, inverse)


def base_covariance(floor_cov, pose: Pose, mount: Mount) -> np.ndarray:
    """A 3×3 image-floor covariance of ``(x, y, yaw)`` as ``base_link``'s 6×6 in ``map`` (ROS order
    x, y, z, roll, pitch, yaw), the lever arm's share included, z/roll/pitch from :data:`OUT_OF_PLANE_VARIANCES`."""
    yaw = floor_to_base(pose, mount).yaw
    c, s = math.cos(yaw), math.sin(yaw)
    lx, ly = mount.translation[0], mount.translation[1]
    # base = (x', -y') - R(yaw) l with yaw = pi/2 - yaw' - top: d/dyaw' of -R(yaw) l is R'(yaw) l
    jac = np.array([[1.0, 0.0, -s * lx - c * ly], [0.0, -1.0, c * lx - s * ly], [0.0, 0.0, -1.0]])
    planar = jac @ np.asarray(floor_cov, float) @ jac.T
    out = np.zeros((6, 6))
    index = [0, 1, 5]
    out[np.ix_(index, index)] = planar
    out[2, 2], out[3, 3], out[4, 4] = OUT_OF_PLANE_VARIANCES
    return out


def mount_transforms(mount: Mount) -> list[tuple[str, str, tuple, tuple]]:
    """``/tf_static`` of a robot with this mount: ``base_link → camera_optical_frame`` (parent, child,
    translation, rotation), never ``odom → base_link`` (the robot's odometry owns that)."""
    return [(BASE_FRAME, CAMERA_FRAME, tuple(mount.translation), tuple(mount.rotation))]


def map_to_pixel(floor_transform, x_m: float, y_m: float) -> tuple[float, float]:
    """The map-image pixel of a point of ``map`` (metres, z up), through the map's pixel → image-floor similarity."""
    m = np.asarray(floor_transform, float)
    u, v = np.linalg.solve(m[:, :2], np.array([x_m, -y_m]) - m[:, 2])
    return float(u), float(v)


def metres_per_pixel(floor_transform) -> float:
    """The scale of the map's pixel → image-floor similarity (m/px)."""
    m = np.asarray(floor_transform, float)
    return float(math.sqrt(abs(np.linalg.det(m[:, :2]))))


def grid_placement(floor_transform, height: int) -> tuple[float, Pose]:
    """Resolution (m/cell) and origin (the outer corner of cell (0, 0), in ``map``) of a map image as a
    ``nav_msgs/OccupancyGrid``, whose rows run towards +y: grid row j is image row ``height − 1 − j``.

    ``floor_transform`` is the map's 2×3 similarity from pixels to the image floor.
    """
    m = np.asarray(floor_transform, float)
    mirror = np.diag([1.0, -1.0])
    axes = mirror @ m[:, :2] @ mirror
    corner = m[:, :2] @ np.array([-0.5, height - 0.5]) + m[:, 2]
    x, y = mirror @ corner
    return float(np.hypot(*axes[:, 0])), Pose(float(x), float(y), math.atan2(axes[1, 0], axes[0, 0]))
