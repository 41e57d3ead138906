"""CDR bytes of the ROS 2 messages groundmap writes, one encoder for files and live views alike.

:class:`datasets._mcap_io.Ros2Writer` puts these bytes in MCAP files and
:mod:`bench._live_view` sends the same bytes over the Foxglove WebSocket
protocol, so a file played back and a live run show the same messages.
"""

from __future__ import annotations

import numpy as np

from . import _ros_messages as ros_messages
from ._message_decoding import typestore
from ._session import Pose, yaw_to_quaternion

#: Indices of x, y and the rotation about z in a ROS 6×6 pose covariance (x, y, z, rx, ry, rz).
PLANAR_AXES = (0, 1, 5)


class Ros2Encoder:
    """Build and serialise the messages of :data:`datasets._ros_messages.DEFINITIONS` (rosbags type store).

    Types the store lacks (Foxglove's annotations) are added to it from their definitions.
    """

    def __init__(self):
        from rosbags.typesys import get_types_from_msg

        self._store = typestore()
        missing = [t for t in ros_messages.DEFINITIONS if t not in self._store.types]
        for type_name in missing:
            self._store.register(get_types_from_msg(ros_messages.DEFINITIONS[type_name], type_name))
        types = self._store.types
        self._Time = types["builtin_interfaces/msg/Time"]
        self._Header = types["std_msgs/msg/Header"]
        self._CompressedImage = types[ros_messages.COMPRESSED_IMAGE]
        self._PoseStamped = types[ros_messages.POSE_STAMPED]
        self._Odometry = types[ros_messages.ODOMETRY]
        self._PoseWithCovarianceStamped = types[ros_messages.POSE_WITH_COVARIANCE_STAMPED]
        self._PoseWithCovariance = types["geometry_msgs/msg/PoseWithCovariance"]
        self._PoseArray = types[ros_messages.POSE_ARRAY]
        self._PoseMsg = types["geometry_msgs/msg/Pose"]
        self._Point = types["geometry_msgs/msg/Point"]
        self._Quaternion = types["geometry_msgs/msg/Quaternion"]

    def message_type(self, type_name: str):
        """The ``rosbags`` class of ``type_name`` (a definition above or one of its dependencies)."""
        try:
            return self._store.types[type_name]
        except KeyError:
            raise KeyError(f"{type_name} is neither in datasets.ros_messages.DEFINITIONS nor a dependency "
                           "of one") from None

    def serialize(self, message, type_name: str) -> bytes:
        return bytes(self._store.serialize_cdr(message, type_name))

    def header(self, stamp_ns: int, frame_id: str):
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
        return self._Header(stamp=self._Time(sec=sec, nanosec=nanosec), frame_id=frame_id)

    def pose(self, pose: Pose, rotation: tuple | None = None):
        """A ``geometry_msgs/msg/Pose`` on the floor (z = 0, yaw as a quaternion about +z, or ``rotation``)."""
        qx, qy, qz, qw = yaw_to_quaternion(pose.yaw) if rotation is None else (float(v) for v in rotation)
        return self._PoseMsg(position=self._Point(x=float(pose.x_m), y=float(pose.y_m), z=0.0),
                             orientation=self._Quaternion(x=qx, y=qy, z=qz, w=qw))

    def compressed_image(self, stamp_ns: int, image_format: str, encoded: np.ndarray, frame_id: str) -> bytes:
        msg = self._CompressedImage(header=self.header(stamp_ns, frame_id), format=image_format,
                                    data=np.ascontiguousarray(encoded.reshape(-1), dtype=np.uint8))
        return self.serialize(msg, ros_messages.COMPRESSED_IMAGE)

    def pose_stamped(self, stamp_ns: int, pose: Pose, frame_id: str, rotation: tuple | None = None) -> bytes:
        msg = self._PoseStamped(header=self.header(stamp_ns, frame_id), pose=self.pose(pose, rotation))
        return self.serialize(msg, ros_messages.POSE_STAMPED)

    def odometry(self, stamp_ns: int, pose: Pose, speed_m_s: float, yaw_rate: float, frame_id: str,
                 child_frame_id: str) -> bytes:
        """A ``nav_msgs/msg/Odometry`` with the measured forward speed and turn rate (covariances 0: unknown)."""
        types, unknown = self._store.types, np.zeros(36, np.float64)
        vector = types["geometry_msgs/msg/Vector3"]
        twist = types["geometry_msgs/msg/Twist"](linear=vector(x=float(speed_m_s), y=0.0, z=0.0),
                                                 angular=vector(x=0.0, y=0.0, z=float(yaw_rate)))
        msg = self._Odometry(
            header=self.header(stamp_ns, frame_id), child_frame_id=child_frame_id,
            pose=self._PoseWithCovariance(pose=self.pose(pose), covariance=unknown),
            twist=types["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=unknown.copy()))
        return self.serialize(msg, ros_messages.ODOMETRY)

    def pose_with_covariance(self, stamp_ns: int, pose: Pose, covariance: np.ndarray, frame_id: str) -> bytes:
        """A ``PoseWithCovarianceStamped`` from a 6×6 covariance (ROS order x, y, z, roll, pitch, yaw), or a
        3×3 one of (x, y, yaw) whose height, roll and pitch rows stay zero."""
        given = np.asarray(covariance, dtype=np.float64)
        if given.shape not in ((3, 3), (6, 6)) or not np.all(np.isfinite(given)):
            raise ValueError(f"covariance must be a finite 3×3 matrix of (x, y, yaw) or a 6×6 one, got {given!r}")
        full = given.copy() if given.shape == (6, 6) else np.zeros((6, 6))
        if given.shape == (3, 3):
            full[np.ix_(PLANAR_AXES, PLANAR_AXES)] = given
        msg = self._PoseWithCovarianceStamped(
            header=self.header(stamp_ns, frame_id),
            pose=self._PoseWithCovariance(pose=self.pose(pose), covariance=full.reshape(-1)))
        return self.serialize(msg, ros_messages.POSE_WITH_COVARIANCE_STAMPED)

    def tf_message(self, stamp_ns: int, transforms) -> bytes:
        """A ``tf2_msgs/msg/TFMessage`` of ``(parent, child, (x, y, z), (qx, qy, qz, qw))`` transforms."""
        types = self._store.types
        vector, transform = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Transform"]
        stamped = types["geometry_msgs/msg/TransformStamped"]
        items = [stamped(header=self.header(stamp_ns, parent), child_frame_id=child,
                         transform=transform(translation=vector(x=float(t[0]), y=float(t[1]), z=float(t[2])),
                                             rotation=self._Quaternion(x=float(q[0]), y=float(q[1]),
                                                                       z=float(q[2]), w=float(q[3]))))
                 for parent, child, t, q in transforms]
        return self.serialize(types[ros_messages.TF_MESSAGE](transforms=items), ros_messages.TF_MESSAGE)

    def occupancy_grid(self, stamp_ns: int, frame_id: str, resolution: float, origin: Pose,
                       cells: np.ndarray) -> bytes:
        """A ``nav_msgs/msg/OccupancyGrid`` of ``cells`` (int8 0..100, row 0 at the origin, rows towards +y)."""
        types = self._store.types
        rows, cols = cells.shape
        info = types["nav_msgs/msg/MapMetaData"](
            map_load_time=self.header(stamp_ns, frame_id).stamp, resolution=float(resolution), width=int(cols),
            height=int(rows), origin=self.pose(origin))
        msg = types[ros_messages.OCCUPANCY_GRID](header=self.header(stamp_ns, frame_id), info=info,
                                                 data=np.ascontiguousarray(cells.reshape(-1), dtype=np.int8))
        return self.serialize(msg, ros_messages.OCCUPANCY_GRID)

    def pose_array(self, stamp_ns: int, poses: list[Pose], frame_id: str) -> bytes:
        msg = self._PoseArray(header=self.header(stamp_ns, frame_id), poses=[self.pose(p) for p in poses])
        return self.serialize(msg, ros_messages.POSE_ARRAY)
