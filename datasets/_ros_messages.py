"""ROS 2 message definitions (``ros2msg`` schema text) that groundmap writes.

MCAP files carry each message type's definition as text so that any reader
can decode it. The text follows the ROS 2 convention that ``ros2 bag record``
and Foxglove use: the type's own fields, then every dependency after a line of
80 ``=`` and a ``MSG: pkg/Type`` header. The header stamp is spelled
``builtin_interfaces/Time stamp`` (ROS 1's ``time stamp`` is refused by
``mcap_ros2``). Comments and constants are left out; they do not change the
wire format. :func:`qos_profile_yaml` is the QoS a channel offers, in the
form rosbag2 stores it.
"""

from __future__ import annotations

SEPARATOR = "=" * 80

_TIME = "int32 sec\nuint32 nanosec\n"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
_POINT = "float64 x\nfloat64 y\nfloat64 z\n"
_QUATERNION = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
_VECTOR3 = "float64 x\nfloat64 y\nfloat64 z\n"
_POSE = "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"

# Short names of every message a definition below may depend on.
_DEPENDENCIES = {
    "builtin_interfaces/Time": _TIME,
    "std_msgs/Header": _HEADER,
    "geometry_msgs/Point": _POINT,
    "geometry_msgs/Quaternion": _QUATERNION,
    "geometry_msgs/Vector3": _VECTOR3,
    "geometry_msgs/Pose": _POSE,
    "geometry_msgs/PoseWithCovariance": "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
    "geometry_msgs/Twist": "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
    "geometry_msgs/TwistWithCovariance": "geometry_msgs/Twist twist\nfloat64[36] covariance\n",
    "geometry_msgs/Transform": "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
    "geometry_msgs/TransformStamped": ("std_msgs/Header header\nstring child_frame_id\n"
                                       "geometry_msgs/Transform transform\n"),
    "nav_msgs/MapMetaData": ("builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\n"
                             "uint32 height\ngeometry_msgs/Pose origin\n"),
    "foxglove_msgs/Point2": "float64 x\nfloat64 y\n",
    "foxglove_msgs/Color": "float64 r\nfloat64 g\nfloat64 b\nfloat64 a\n",
    "foxglove_msgs/CircleAnnotation": (
        "builtin_interfaces/Time timestamp\nfoxglove_msgs/Point2 position\nfloat64 diameter\n"
        "float64 thickness\nfoxglove_msgs/Color fill_color\nfoxglove_msgs/Color outline_color\n"),
    "foxglove_msgs/PointsAnnotation": (
        "builtin_interfaces/Time timestamp\nuint8 type\nfoxglove_msgs/Point2[] points\n"
        "foxglove_msgs/Color outline_color\nfoxglove_msgs/Color[] outline_colors\n"
        "foxglove_msgs/Color fill_color\nfloat64 thickness\n"),
    "foxglove_msgs/TextAnnotation": (
        "builtin_interfaces/Time timestamp\nfoxglove_msgs/Point2 position\nstring text\n"
        "float64 font_size\nfoxglove_msgs/Color text_color\nfoxglove_msgs/Color background_color\n"),
}


def _definition(body: str, dependencies: list[str]) -> str:
    parts = [body]
    for name in dependencies:
        parts.append(f"{SEPARATOR}\nMSG: {name}\n{_DEPENDENCIES[name]}")
    return "".join(parts)


COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
IMAGE = "sensor_msgs/msg/Image"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
#: A pose with its 6×6 covariance (row-major over x, y, z and the rotations about x, y, z), as
#: AMCL and robot_localization publish it; Foxglove's 3D panel draws the covariance ellipse.
POSE_WITH_COVARIANCE_STAMPED = "geometry_msgs/msg/PoseWithCovarianceStamped"
#: Several poses in one frame (a tracker's hypotheses); Foxglove's 3D panel draws them as arrows.
POSE_ARRAY = "geometry_msgs/msg/PoseArray"
ODOMETRY = "nav_msgs/msg/Odometry"
#: A metric map (cells of 0..100, row 0 at the origin's y): a ROS map, drawn under poses in 3D panels.
OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
#: Transforms between frames; on ``/tf_static`` (latched) the frames that do not move.
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
#: Foxglove's drawing on an image (its Image panel overlays it): circles, lines and labels in
#: image pixels whose origin is the top-left CORNER of the top-left pixel.
IMAGE_ANNOTATIONS = "foxglove_msgs/msg/ImageAnnotations"
#: ``PointsAnnotation.type`` of a closed polygon (``0-1, ..., n-0``) and of a connected line (``0-1, 1-2, ...``).
LINE_LOOP, LINE_STRIP = 2, 3

#: ``ros2msg`` schema text of every ROS 2 type groundmap can write, by full type name.
DEFINITIONS: dict[str, str] = {
    COMPRESSED_IMAGE: _definition(
        "std_msgs/Header header\nstring format\nuint8[] data\n",
        ["std_msgs/Header", "builtin_interfaces/Time"]),
    IMAGE: _definition(
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
        "uint8 is_bigendian\nuint32 step\nuint8[] data\n",
        ["std_msgs/Header", "builtin_interfaces/Time"]),
    POSE_STAMPED: _definition(
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
        ["std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Pose",
         "geometry_msgs/Point", "geometry_msgs/Quaternion"]),
    POSE_WITH_COVARIANCE_STAMPED: _definition(
        "std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n",
        ["std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/PoseWithCovariance",
         "geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion"]),
    POSE_ARRAY: _definition(
        "std_msgs/Header header\ngeometry_msgs/Pose[] poses\n",
        ["std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Pose", "geometry_msgs/Point",
         "geometry_msgs/Quaternion"]),
    ODOMETRY: _definition(
        "std_msgs/Header header\nstring child_frame_id\n"
        "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
        ["std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/PoseWithCovariance",
         "geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion",
         "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist", "geometry_msgs/Vector3"]),
    OCCUPANCY_GRID: _definition(
        "std_msgs/Header header\nnav_msgs/MapMetaData info\nint8[] data\n",
        ["std_msgs/Header", "builtin_interfaces/Time", "nav_msgs/MapMetaData", "geometry_msgs/Pose",
         "geometry_msgs/Point", "geometry_msgs/Quaternion"]),
    TF_MESSAGE: _definition(
        "geometry_msgs/TransformStamped[] transforms\n",
        ["geometry_msgs/TransformStamped", "std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Transform",
         "geometry_msgs/Vector3", "geometry_msgs/Quaternion"]),
    IMAGE_ANNOTATIONS: _definition(
        "foxglove_msgs/CircleAnnotation[] circles\nfoxglove_msgs/PointsAnnotation[] points\n"
        "foxglove_msgs/TextAnnotation[] texts\n",
        ["foxglove_msgs/CircleAnnotation", "builtin_interfaces/Time", "foxglove_msgs/Point2",
         "foxglove_msgs/Color", "foxglove_msgs/PointsAnnotation", "foxglove_msgs/TextAnnotation"]),
}


def definition(type_name: str) -> bytes:
    """Schema data (UTF-8 ``ros2msg`` text) of a ROS 2 message type.

    Parameters
    ----------
    type_name : str
        Full type name such as ``"sensor_msgs/msg/CompressedImage"``.
    """
    return DEFINITIONS[type_name].encode()


def qos_profile_yaml(*, latched: bool = False) -> str:
    """A channel's ``offered_qos_profiles`` as rosbag2 stores it (YAML, its numeric enums).

    Reliable, keep last 1; ``latched`` gives transient-local durability (a late
    subscriber still gets the last message, as for a map), else volatile.
    Zero durations mean the defaults (no deadline, lifespan or lease).
    """
    durability = 1 if latched else 2
    zero = "\n    sec: 0\n    nsec: 0"
    return (f"- history: 1\n  depth: 1\n  reliability: 1\n  durability: {durability}\n"
            f"  deadline:{zero}\n  lifespan:{zero}\n  liveliness: 1\n"
            f"  liveliness_lease_duration:{zero}\n  avoid_ros_namespace_conventions: false")
