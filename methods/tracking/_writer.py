"""The MCAP file of ``groundmap track``: a localizer's outputs, as Foxglove and ROS 2 tools show them.

In REP 105's frames (:mod:`datasets._frames`): ``base_link``'s pose in ``map``
on :data:`POSE_TOPIC` and the camera's on :data:`CAMERA_POSE_TOPIC`, the
covariance on :data:`POSE_COV_TOPIC` (when the tracker keeps one), the
hypotheses still in the running on :data:`HYPOTHESES_TOPIC`, ``map → odom``
on ``/tf`` at each confident pose (``map → base_link`` without odometry),
``base_link → camera_optical_frame`` on ``/tf_static``; the map latched as a
metric grid on :data:`GRID_TOPIC` and as the gray mosaic on
:data:`MAP_TOPIC`, with the pose in map pixels on :data:`POSE_PX_TOPIC` and,
for Foxglove's Image panel, the camera footprint, trail and hypotheses drawn
over that mosaic on :data:`ANNOTATIONS_TOPIC`. A live view
(:class:`bench._live_view.LiveView`) given to the writer gets every message
as it is written.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from ..._pictures import png_bytes
from ...datasets import _ros_messages as ros_messages
from ...datasets._frames import (
    BASE_FRAME,
    MAP_FRAME,
    ODOM_FRAME,
    PIXEL_FRAME,
    READING_REP103,
    Mount,
    base_covariance,
    camera_rotation,
    floor_to_base,
    floor_to_map,
    grid_placement,
    map_to_odom,
    mount_transforms,
)
from ...datasets._mcap_io import Ros2Writer
from ...datasets._session import Pose, yaw_to_quaternion
from ...datasets._session_poses import PoseTrack
from .. import Estimate, GroundMap
from ._tracker import GLOBAL, LOST, PREDICTED, TRACK, WIDE, Step

POSE_TOPIC = "/groundmap/pose"
CAMERA_POSE_TOPIC = "/groundmap/camera_pose"
POSE_COV_TOPIC = "/groundmap/pose_cov"
HYPOTHESES_TOPIC = "/groundmap/hypotheses"
POSE_PX_TOPIC = "/groundmap/pose_px"
MAP_TOPIC = "/groundmap/map"
GRID_TOPIC = "/groundmap/map_grid"
ANNOTATIONS_TOPIC = "/groundmap/annotations"
TF_TOPIC = "/tf"
MAP_FRAME_ID = PIXEL_FRAME
#: Every channel of a track output with its type and whether it is latched: a live view advertises
#: them all before it accepts a client.
CHANNELS = ((POSE_TOPIC, ros_messages.POSE_STAMPED, False), (CAMERA_POSE_TOPIC, ros_messages.POSE_STAMPED, False),
            (POSE_COV_TOPIC, ros_messages.POSE_WITH_COVARIANCE_STAMPED, False),
            (HYPOTHESES_TOPIC, ros_messages.POSE_ARRAY, False), (POSE_PX_TOPIC, ros_messages.POSE_STAMPED, False),
            (MAP_TOPIC, ros_messages.COMPRESSED_IMAGE, True), (GRID_TOPIC, ros_messages.OCCUPANCY_GRID, True),
            (ANNOTATIONS_TOPIC, ros_messages.IMAGE_ANNOTATIONS, False), (TF_TOPIC, ros_messages.TF_MESSAGE, False),
            ("/tf_static", ros_messages.TF_MESSAGE, True))
#: How many past positions the drawn trail keeps.
TRAIL_LENGTH = 300

#: Footprint colour (RGBA) per mode: green tracked, yellow found in the wide window, orange global,
#: grey carried by the motion alone, red lost.
MODE_COLOURS = {TRACK: (0.1, 0.9, 0.2, 1.0), WIDE: (1.0, 0.9, 0.1, 1.0), GLOBAL: (1.0, 0.6, 0.0, 1.0),
                PREDICTED: (0.6, 0.6, 0.6, 1.0), LOST: (1.0, 0.1, 0.1, 1.0)}
#: Outline of the hypotheses other than the answer (white).
HYPOTHESIS_COLOUR = (1.0, 1.0, 1.0, 0.9)
def floor_pose(gmap: GroundMap, estimate: Estimate) -> Pose:
    """The estimate in floor metres: position through ``gmap.to_floor``, yaw plus the map's rotation."""
    return map_to_floor(gmap, estimate.x_px, estimate.y_px, estimate.yaw)


def map_to_floor(gmap: GroundMap, x_px: float, y_px: float, yaw: float) -> Pose:
    """A map pose in floor metres (:meth:`GroundMap.to_floor`, the yaw turned by the map's rotation)."""
    m = gmap.floor_transform()
    x_m, y_m = gmap.to_floor(x_px, y_px)
    return Pose(x_m, y_m, yaw + math.atan2(m[1, 0], m[0, 0]))


def floor_covariance(gmap: GroundMap, covariance: np.ndarray, at: tuple[float, float] | None = None) -> np.ndarray:
    """A covariance of ``(x_px, y_px, yaw)`` carried to floor metres by the map's floor transform, plus
    the uncertainty of that transform at map pixel ``at`` (:func:`map_frame_variance`): the tracker
    knows where the robot is on the map; where the map lies on the floor is known only as well as the
    survey's recorded poses placed it."""
    jac = np.eye(3)
    jac[:2, :2] = gmap.floor_transform()[:, :2]
    out = jac @ np.asarray(covariance, float) @ jac.T
    if at is not None:
        out[:2, :2] += np.eye(2) * map_frame_variance(gmap, at)
    return out


def map_frame_variance(gmap: GroundMap, at: tuple[float, float]) -> float:
    """Variance (m², per axis) of the floor position the map's floor transform gives map pixel ``at``.

    The transform is a similarity fitted to the survey frames' placements and recorded poses; as for
    a line fit, its error at a place is the residuals' variance times ``1/n + d²/Σd_i²`` (``d`` the
    distance from the frames' centroid), with the four parameters of a similarity taken out.
    """
    key = "map_frame_variance"
    if key not in gmap.cache:
        m = gmap.floor_transform()
        placed = gmap.placements[:, :2]
        fitted = placed @ m[:, :2].T + m[:, 2]
        residuals = np.asarray(gmap.frame_poses)[:, :2] - fitted
        n = len(placed)
        sigma2 = float((residuals ** 2).sum()) / max(2 * n - 4, 1)
        centroid = placed.mean(axis=0)
        spread = float(((placed - centroid) ** 2).sum())
        gmap.cache[key] = (sigma2, n, centroid, spread)
    sigma2, n, centroid, spread = gmap.cache[key]
    d2 = float(((np.asarray(at, float) - centroid) ** 2).sum())
    return sigma2 * (1.0 / n + (d2 / spread if spread > 0 else 0.0))


def map_grid(gmap: GroundMap) -> tuple[float, Pose, np.ndarray]:
    """The map as an occupancy grid in ``map``: resolution (m/cell), origin and int8 cells (dark = 100)."""
    resolution, origin = grid_placement(gmap.floor_transform(), gmap.gray.shape[0])
    gray = np.asarray(gmap.gray, np.uint16)
    cells = ((255 - gray[::-1]) * 100 // 255).astype(np.int8)
    return resolution, origin, cells


def map_png(gmap: GroundMap) -> np.ndarray:
    """The map's gray mosaic as PNG bytes."""
    return png_bytes(np.ascontiguousarray(gmap.gray), "map mosaic")


class TrackWriter(Ros2Writer):
    """The MCAP file of ``groundmap track``: poses in floor metres and map pixels, the map, a drawing.

    Parameters
    ----------
    path : path-like
        Output ``.mcap`` file, written as frames come (a crash keeps what was flushed).
    gmap : GroundMap
        The map tracked in; its gray mosaic is written once (PNG), stamped
        like the first frame so that a player starts there.
    meta : dict, optional
        More of the ``groundmap`` metadata record (role ``track``).
    live_view : LiveView, optional
        Gets every message as it is written (``publish``) and each frame's
        stamp (``broadcast_time``).
    mount : Mount, optional
        ``base_link → camera_optical_frame`` (default: the camera straight over ``base_link``).
    odometry : list of (int, Pose), optional
        The robot's odometry as camera image-floor poses (as sessions read it); gives ``map → odom``.
    """

    def __init__(self, path, gmap: GroundMap, *, meta: dict | None = None, live_view=None,
                 mount: Mount | None = None, odometry=None):
        gmap.floor_transform()   # a map without floor poses fails here, before the file is begun
        # encoded before the file is begun (a 2000×2000 PNG takes ~0.1 s; a Ctrl-C meanwhile leaves no
        # file without its footer), written with the first frame's stamp
        self._map_png = map_png(gmap)
        self._grid = map_grid(gmap)
        super().__init__(path, role="track", mm_per_px=gmap.mm_per_px,
                         meta={"method": gmap.method, "pose_topic": POSE_TOPIC, "frames": READING_REP103,
                               **(meta or {})}, image_format="png",
                         mirror=live_view.publish if live_view is not None else None)
        self.gmap = gmap
        self.mount = mount or Mount()
        self._odometry = PoseTrack(odometry, 1 << 62) if odometry else None
        self.live_view = live_view
        self.poses_written = 0
        self._map_written = False
        self._trail: deque[tuple[float, float]] = deque(maxlen=TRAIL_LENGTH)
        self._trail_points: deque = deque(maxlen=TRAIL_LENGTH)   # the same as Point2 messages, made once

    def add(self, stamp_ns: int, step: Step, image_size: tuple[int, int]) -> None:
        """Write one frame's answer, stamped like the frame (the map first, once).

        A located answer gives a pose on :data:`POSE_TOPIC` and
        :data:`POSE_PX_TOPIC`, and with a covariance one on
        :data:`POSE_COV_TOPIC`; a tracker of several hypotheses lists them on
        :data:`HYPOTHESES_TOPIC` every frame (none when lost); every frame
        gets a drawing on :data:`ANNOTATIONS_TOPIC` (the footprint only when
        located).
        """
        if self.live_view is not None:
            self.live_view.broadcast_time(stamp_ns)
        if not self._map_written:
            self.write_map(stamp_ns)
        estimate = step.estimate
        if estimate.located:
            pose = floor_pose(self.gmap, estimate)
            base = floor_to_base(pose, self.mount)
            self.add_pose(POSE_TOPIC, stamp_ns, base, frame_id=MAP_FRAME)
            camera = floor_to_map(pose)
            self.add_pose(CAMERA_POSE_TOPIC, stamp_ns, camera, frame_id=MAP_FRAME, rotation=camera_rotation(camera.yaw))
            if step.covariance is not None:
                cov = floor_covariance(self.gmap, step.covariance, at=(estimate.x_px, estimate.y_px))
                self.add_pose_with_covariance(POSE_COV_TOPIC, stamp_ns, base, base_covariance(cov, pose, self.mount),
                                              frame_id=MAP_FRAME)
            if step.confident:
                self._localise(stamp_ns, base)
            self.add_pose(POSE_PX_TOPIC, stamp_ns, Pose(estimate.x_px, estimate.y_px, estimate.yaw),
                          frame_id=MAP_FRAME_ID)
            self._trail.append((estimate.x_px, estimate.y_px))
            self._trail_points.append(self._point(estimate.x_px, estimate.y_px))
            self.poses_written += 1
        if step.covariance is not None or step.hypotheses:
            poses = [floor_to_base(map_to_floor(self.gmap, x, y, yaw), self.mount) for x, y, yaw, _ in step.hypotheses]
            self.add_serialized(HYPOTHESES_TOPIC, ros_messages.POSE_ARRAY, stamp_ns,
                                self.encoder.pose_array(stamp_ns, poses, MAP_FRAME))
        self.add_message(ANNOTATIONS_TOPIC, ros_messages.IMAGE_ANNOTATIONS, stamp_ns,
                         self._drawing(stamp_ns, step, image_size))

    def _localise(self, stamp_ns: int, base: Pose) -> None:
        """``map → odom`` on ``/tf`` (REP 105) from a confident pose and the odometry at its stamp;
        ``map → base_link`` when there is no odometry to hang it on."""
        if self._odometry is None:
            child, where = BASE_FRAME, base
        else:
            at = self._odometry.at(stamp_ns)
            if at is None:
                return
            child, where = ODOM_FRAME, map_to_odom(base, floor_to_base(at, self.mount))
        self.add_transforms(stamp_ns, [(MAP_FRAME, child, (where.x_m, where.y_m, 0.0), yaw_to_quaternion(where.yaw))])

    def write_map(self, stamp_ns: int) -> None:
        """Write the map, latched, as the gray mosaic on :data:`MAP_TOPIC` and the metric grid on
        :data:`GRID_TOPIC`, and ``base_link → camera_optical_frame`` on ``/tf_static`` (done by the first
        :meth:`add`)."""
        self.channel(MAP_TOPIC, ros_messages.COMPRESSED_IMAGE, latched=True)
        self.channel(GRID_TOPIC, ros_messages.OCCUPANCY_GRID, latched=True)
        self.add_static_transforms(stamp_ns, mount_transforms(self.mount))
        self.add_encoded_image(MAP_TOPIC, stamp_ns, "png", self._map_png, frame_id=MAP_FRAME_ID)
        resolution, origin, cells = self._grid
        self.add_serialized(GRID_TOPIC, ros_messages.OCCUPANCY_GRID, stamp_ns,
                            self.encoder.occupancy_grid(stamp_ns, MAP_FRAME, resolution, origin, cells))
        self._map_written = True

    def close(self) -> None:
        if not self._closed and not self._map_written:
            self.write_map(0)   # no frame came: the file still shows the map
        super().close()

    def _point(self, x_px: float, y_px: float):
        """A map position as a Foxglove ``Point2``: annotation pixels start at the top-left corner of
        pixel (0, 0), map pixels at its centre."""
        return self.message_type("foxglove_msgs/msg/Point2")(x=float(x_px) + 0.5, y=float(y_px) + 0.5)

    def _drawing(self, stamp_ns: int, step: Step, image_size: tuple[int, int]):
        """Foxglove ``ImageAnnotations`` over the map: footprint, centre, trail, hypotheses and a label."""
        t = self.message_type
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
        stamp = t("builtin_interfaces/msg/Time")(sec=sec, nanosec=nanosec)
        Color = t("foxglove_msgs/msg/Color")
        Points = t("foxglove_msgs/msg/PointsAnnotation")
        point = self._point

        def lines(kind: int, points, rgba):
            return Points(timestamp=stamp, type=kind, points=points, outline_color=Color(*rgba),
                          outline_colors=[], fill_color=Color(0.0, 0.0, 0.0, 0.0), thickness=3.0)

        estimate = step.estimate
        colour = MODE_COLOURS[step.mode]
        shapes = [lines(ros_messages.LINE_STRIP, list(self._trail_points), (0.2, 0.5, 1.0, 0.8))]
        circles, label = [], f"{step.mode} {estimate.confidence:.2f}"
        if step.covariance is not None:
            label = (f"{step.mode}, confident" if step.confident else
                     f"{step.mode}, {len(step.hypotheses)} hypotheses")
        for x, y, _, _ in step.hypotheses[1:]:
            circles.append(t("foxglove_msgs/msg/CircleAnnotation")(
                timestamp=stamp, position=point(x, y), diameter=24.0, thickness=2.0,
                fill_color=Color(0.0, 0.0, 0.0, 0.0), outline_color=Color(*HYPOTHESIS_COLOUR)))
        if estimate.located:
            corners = footprint(estimate, image_size)
            shapes.append(lines(ros_messages.LINE_LOOP, [point(x, y) for x, y in corners], colour))
            circles.append(t("foxglove_msgs/msg/CircleAnnotation")(
                timestamp=stamp, position=point(estimate.x_px, estimate.y_px), diameter=12.0, thickness=3.0,
                fill_color=Color(*colour), outline_color=Color(*colour)))
            where = point(*corners[0])
        else:
            label = "lost" if step.mode == LOST else "not located"
            where = point(*(self._trail[-1] if self._trail else (0.0, 0.0)))
        text = t("foxglove_msgs/msg/TextAnnotation")(
            timestamp=stamp, position=where, text=label, font_size=28.0,
            text_color=Color(1.0, 1.0, 1.0, 1.0), background_color=Color(0.0, 0.0, 0.0, 0.6))
        return t(ros_messages.IMAGE_ANNOTATIONS)(circles=circles, points=shapes, texts=[text])


def footprint(estimate: Estimate, image_size: tuple[int, int]) -> list[tuple[float, float]]:
    """Map-pixel corners of the located image (top-left, top-right, bottom-right, bottom-left)."""
    height, width = image_size
    c, s = math.cos(estimate.yaw), math.sin(estimate.yaw)
    corners = [(-width / 2, -height / 2), (width / 2, -height / 2), (width / 2, height / 2),
               (-width / 2, height / 2)]
    return [(estimate.x_px + c * u - s * v, estimate.y_px + s * u + c * v) for u, v in corners]
