"""Sessions in MCAP, the one front door: write groundmap's ROS 2 files, read anyone's bags.

Writing (:mod:`datasets._mcap_writer`: :class:`SessionWriter`,
:func:`write_session`, the base :class:`Ros2Writer` for any topics) produces
a ``ros2`` profile file that ROS 2 tools, Foxglove and ``rosbags`` read.
Reading finds and walks the bag (:mod:`datasets._bag_discovery`:
:func:`load_bag`) and decodes it into a session (:mod:`datasets._session_decode`:
:func:`session_from_bag`, :func:`read_session`). Import from here; the three
modules are how the work is split, not three places to know.
"""

from ._bag_discovery import ROSBAG2_METADATA, Bag, RawMessage, TopicInfo, bag_files, load_bag, mixed_roles
from ._mcap_writer import (
                           ATTACHMENT_NAME,
                           COMPRESSIONS,
                           DEFAULT_CHUNK_SIZE,
                           IMAGE_FRAME_ID,
                           IMAGE_TOPIC,
                           METADATA_NAME,
                           ODOMETRY_CHILD_FRAME_ID,
                           ODOMETRY_FRAME_ID,
                           ODOMETRY_TOPIC,
                           PIXEL_FRAME_ID,
                           POSE_FRAME_ID,
                           POSE_TOPIC,
                           ROLES,
                           TF_STATIC_TOPIC,
                           Ros2Writer,
                           SessionWriter,
                           qos_profile_yaml,
                           write_session,
)
from ._session_decode import ReadReport, SessionWarning, read_session, session_from_bag, topic_poses, warn_about

__all__ = ["ATTACHMENT_NAME", "Bag", "COMPRESSIONS", "DEFAULT_CHUNK_SIZE", "IMAGE_FRAME_ID", "IMAGE_TOPIC",
           "METADATA_NAME", "ODOMETRY_CHILD_FRAME_ID", "ODOMETRY_FRAME_ID", "ODOMETRY_TOPIC",
           "PIXEL_FRAME_ID", "POSE_FRAME_ID", "POSE_TOPIC", "ROLES", "ROSBAG2_METADATA", "RawMessage",
           "ReadReport", "Ros2Writer", "SessionWarning", "SessionWriter", "TF_STATIC_TOPIC", "TopicInfo",
           "bag_files", "load_bag", "mixed_roles", "qos_profile_yaml", "read_session", "session_from_bag",
           "topic_poses", "warn_about", "write_session"]
