"""Sessions of floor pictures: types, MCAP read/write, recorder, synthetic floors."""

from ..errors import UserError
from ._plan import SurveyPlan, plan_of
from ._session import Frame, Pose, Session, pixel_to_floor

__all__ = ["Frame", "Pose", "Session", "SurveyPlan", "UserError", "pixel_to_floor", "plan_of",
           "read_session", "write_session"]


def read_session(path, *, mm_per_px=None, image_topic=None, pose_topic=None, **reading):
    """Read a session from an MCAP file or rosbag2 folder (see :mod:`datasets._mcap_io`; ``reading``:
    ``camera_extrinsics``, ``max_pose_gap_ms``, ``require_poses``)."""
    from ._mcap_io import read_session as _read

    return _read(path, mm_per_px=mm_per_px, image_topic=image_topic, pose_topic=pose_topic, **reading)


def write_session(session, path, **options):
    """Write a session to an MCAP file (see :mod:`datasets._mcap_io`)."""
    from ._mcap_io import write_session as _write

    return _write(session, path, **options)
