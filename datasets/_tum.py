"""TUM trajectories: one pose a line, ``timestamp tx ty tz qx qy qz qw``.

The format of the TUM RGB-D benchmark's ground truth, read by ``evo`` and
most SLAM evaluation tools, and the one PathTex ships its paths in.
``timestamp`` is in seconds (any number of decimals), the position in
metres, the orientation a unit quaternion; lines starting with ``#`` and
blank lines are comments. groundmap keeps the floor-plane part: ``tx``,
``ty`` and the heading of the image's column axis (``tz`` dropped).

Which way the camera looks decides the floor plane. groundmap's floor frame
has +z into the floor (image rows run along +y, as seen from the camera), so
a camera whose optical axis (its +z) is the world's +z is read as it stands.
A downward camera in a z-up world, in the optical-frame convention, is the
same camera rolled 180°: its optical axis is the world's -z, and the image
seen from above is mirrored; its floor pose is ``(tx, -ty)`` and the
heading of its column axis mirrored the same way. That is detected from the
quaternion (not assumed), must hold for the whole file, and a camera tilted
more than :data:`MAX_TILT_DEG` from either is refused by line. A robot *body*
in a z-up world (REP 103's ``base_link``: z up) has the same quaternion as a
camera looking along +z; read with ``body_frame=True`` its poses are
``base_link``'s, carried to the camera by a mount (:mod:`datasets._frames`),
and a pose not standing up is refused by line. Timestamps are read digit by
digit, so nanoseconds survive.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError
from ._atomic import atomic_path
from ._session import Pose, yaw_to_quaternion

#: A camera whose optical axis is further than this from the floor's normal is not looking down.
MAX_TILT_DEG = 30.0

_STAMP = re.compile(r"^([+-]?)(\d*)(?:\.(\d*))?$")


def parse_stamp_ns(text: str) -> int:
    """Seconds as written (``1305031102.175304``) to integer nanoseconds, without rounding through a float.

    Raises
    ------
    ValueError
        When ``text`` is not a plain decimal number.
    """
    match = _STAMP.match(text)
    if not match or not (match.group(2) or match.group(3)):
        return int(round(float(text) * 1e9))      # exponent forms: a float is all they carry
    sign, whole, fraction = match.group(1), match.group(2) or "0", (match.group(3) or "")
    ns = int(whole) * 10**9 + int((fraction + "000000000")[:9])
    if len(fraction) > 9 and fraction[9] >= "5":
        ns += 1
    return -ns if sign == "-" else ns


def format_stamp(stamp_ns: int) -> str:
    """Integer nanoseconds as seconds with nine decimals."""
    sign = "-" if stamp_ns < 0 else ""
    seconds, ns = divmod(abs(int(stamp_ns)), 10**9)
    return f"{sign}{seconds}.{ns:09d}"


@dataclass
class TumTrajectory:
    """A TUM file read: ``(stamp_ns, Pose)`` in file order, and whether its world was z-up (mirrored)."""

    poses: list[tuple[int, Pose]]
    mirrored: bool = False


def _axes(qx: float, qy: float, qz: float, qw: float) -> tuple[tuple[float, float], float]:
    """The floor-plane direction of the camera's column axis (its +x) and the z part of its optical axis."""
    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    x, y, z, w = qx / n, qy / n, qz / n, qw / n
    column = (1 - 2 * (y * y + z * z), 2 * (x * y + w * z))
    optical_z = 1 - 2 * (x * x + y * y)
    return column, optical_z


def read_tum_trajectory(path, *, body_frame: bool = False, mount=None) -> TumTrajectory:
    """Read a TUM trajectory with the way its camera looks (see the module's docstring).

    ``body_frame`` reads the poses as a robot body's in a z-up world, the camera on ``mount``
    (a :class:`datasets._frames.Mount`; default: straight over the body, image top forward).

    Raises
    ------
    UserError
        Missing file, a line without 8 numbers, a zero quaternion, a camera
        not looking down, a file mixing z-up and z-down cameras; the message
        names the file and line.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise UserError(f"{path}: cannot read the TUM trajectory ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a text file; a TUM trajectory has lines "
                        "'timestamp tx ty tz qx qy qz qw'") from None
    out, mirrored, first = [], None, None
    limit = math.cos(math.radians(MAX_TILT_DEG))
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.replace(",", " ").split()
        if not fields or fields[0].startswith("#"):
            continue
        where = f"{path}:{number}"
        if len(fields) != 8:
            raise UserError(f"{where}: {len(fields)} fields, a TUM pose has 8: 'timestamp tx ty tz qx qy qz qw'")
        try:
            stamp = parse_stamp_ns(fields[0])
            tx, ty, _tz, qx, qy, qz, qw = (float(f) for f in fields[1:])
        except ValueError:
            raise UserError(f"{where}: {line.strip()!r} is not 8 numbers") from None
        if not all(math.isfinite(v) for v in (tx, ty, qx, qy, qz, qw)):
            raise UserError(f"{where}: a position or quaternion is not finite")
        if qx * qx + qy * qy + qz * qz + qw * qw < 1e-12:
            raise UserError(f"{where}: the quaternion is zero; a TUM orientation is a unit quaternion")
        (cx, cy), optical_z = _axes(qx, qy, qz, qw)
        if body_frame:
            out.append((stamp, _body_pose(where, tx, ty, (qx, qy, qz, qw), optical_z, mount)))
            continue
        if abs(optical_z) < limit:
            tilt = math.degrees(math.acos(min(1.0, abs(optical_z))))
            raise UserError(f"{where}: the camera is tilted {tilt:.0f}° from the floor's normal; groundmap "
                            f"needs a camera looking down (within {MAX_TILT_DEG:g}°)")
        flipped = optical_z < 0
        if mirrored is None:
            mirrored, first = flipped, number
        elif flipped != mirrored:
            raise UserError(f"{where}: the camera looks {'up' if flipped else 'down'} the world's z axis but "
                            f"at line {first} {'down' if flipped else 'up'} it; one trajectory has one floor")
        if flipped:
            ty, cy = -ty, -cy
        out.append((stamp, Pose(tx, ty, math.atan2(cy, cx))))
    return TumTrajectory(out, bool(mirrored))


def _body_pose(where: str, tx: float, ty: float, q, up: float, mount) -> Pose:
    """A z-up body's TUM pose as the camera's image-floor pose (:func:`datasets._frames.base_to_floor`)."""
    from ._frames import Mount, base_to_floor
    from ._session import quaternion_to_yaw

    if up < math.cos(math.radians(MAX_TILT_DEG)):
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, up))))
        raise UserError(f"{where}: the body's z axis is {tilt:.0f}° from up; a robot body in a z-up world "
                        f"stands within {MAX_TILT_DEG:g}° of it (leave out --body-frame for camera poses)")
    return base_to_floor(Pose(tx, ty, quaternion_to_yaw(*q)), mount or Mount())


def read_tum(path) -> list[tuple[int, Pose]]:
    """Read a TUM trajectory's floor poses.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    list of (int, Pose)
        Header stamp in nanoseconds and the floor-plane pose, in file order
        (mirrored into groundmap's floor when the file's world is z-up,
        :func:`read_tum_trajectory`).

    Raises
    ------
    UserError
        As :func:`read_tum_trajectory`.
    """
    return read_tum_trajectory(path).poses


def write_tum(path, poses, *, comment: str | None = None) -> Path:
    """Write ``(stamp_ns, Pose)`` pairs as a TUM trajectory, atomically.

    Parameters
    ----------
    path : path-like
    poses : iterable of (int, Pose)
        Stamp in nanoseconds and pose; ``tz`` is written 0 and the
        orientation as the quaternion of the yaw about +z.
    comment : str, optional
        Written first as ``# comment`` lines.

    Returns
    -------
    pathlib.Path
    """
    path = Path(path)
    lines = [f"# {row}" for row in (comment.splitlines() if comment else [])]
    lines.append("# timestamp tx ty tz qx qy qz qw")
    for stamp, pose in poses:
        qx, qy, qz, qw = yaw_to_quaternion(pose.yaw)
        lines.append(f"{format_stamp(stamp)} {pose.x_m:.9f} {pose.y_m:.9f} 0 "
                     f"{qx:.9f} {qy:.9f} {qz:.9f} {qw:.9f}")
    try:
        with atomic_path(path) as tmp:
            tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    except OSError as exc:
        raise UserError(f"{path}: cannot write the TUM trajectory ({exc.strerror})") from None
    return path
