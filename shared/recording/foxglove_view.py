"""Derived Foxglove channels for looking at a run (pure): what a viewer draws, not bus messages.

- ``tracker/track`` -> ``.../track/annotations`` (``foxglove.ImageAnnotations``): the box as a
  line loop and the centre as a circle, coloured by PL (0 green, 1 amber, 2 red), and a label;
- ``RobotPose`` -> ``<key>/pose`` (``foxglove.PoseInFrame``) and ``/tf``
  (``foxglove.FrameTransform``, ``map`` or ``odom`` -> ``base_link``);
- ``TargetPose`` -> ``<key>/pose`` (``foxglove.PoseInFrame`` in ``map``);
- both routes -> ``/routes`` (``foxglove.SceneUpdate``): one line segment entity per step of at
  least ``min_step_m``, so a viewer that joins late still gets the whole route from the file,
  and no message repeats the route so far.

The readers ignore these channels: the bus messages they come from are recorded beside them.
"""

from __future__ import annotations

import math
from typing import Any

from foxglove.messages import (
    CircleAnnotation,
    Color,
    FrameTransform,
    ImageAnnotations,
    LinePrimitive,
    LinePrimitiveLineType,
    Point2,
    Point3,
    PointsAnnotation,
    PointsAnnotationType,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    TextAnnotation,
    Vector3,
)

from shared.recording.foxglove_codec import Item, timestamp
from shared.schemas import Message, RobotPose, TargetPose, TargetTrack

PL_COLORS = {0: (0.1, 0.8, 0.2), 1: (1.0, 0.65, 0.0), 2: (0.9, 0.1, 0.1)}
"""RGB of PL 0 (credible), 1 (not credible), 2 (lost), shared with the live page"""
ROUTE_COLORS = {"robot": (0.15, 0.35, 0.95), "person": (0.9, 0.1, 0.1)}
ROUTES_TOPIC = "/routes"
TF_TOPIC = "/tf"


def _color(rgb: tuple[float, float, float], alpha: float = 1.0) -> Color:
    return Color(r=rgb[0], g=rgb[1], b=rgb[2], a=alpha)


def _yaw_quaternion(yaw: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def track_annotations(track: TargetTrack) -> ImageAnnotations:
    stamp = timestamp(track.stamp_ns)
    rgb = PL_COLORS[track.pl]
    b = track.box
    corners = [Point2(x=b.x, y=b.y), Point2(x=b.x + b.w, y=b.y), Point2(x=b.x + b.w, y=b.y + b.h),
               Point2(x=b.x, y=b.y + b.h)]
    return ImageAnnotations(
        points=[PointsAnnotation(timestamp=stamp, type=PointsAnnotationType.LineLoop, points=corners,
                                 outline_color=_color(rgb), thickness=3.0)],
        circles=[CircleAnnotation(timestamp=stamp, position=Point2(x=track.center[0], y=track.center[1]),
                                  diameter=12.0, thickness=3.0, outline_color=_color(rgb),
                                  fill_color=_color(rgb, 0.4))],
        texts=[TextAnnotation(timestamp=stamp, position=Point2(x=b.x, y=max(0.0, b.y - 4.0)),
                              text=f"PL {track.pl}  PSR {track.psr:.1f}  {track.depth_m:.2f} m", font_size=14.0,
                              text_color=_color((1.0, 1.0, 1.0)), background_color=_color(rgb, 0.7))])


def pose_in_frame(stamp_ns: int, frame_id: str, x: float, y: float, yaw: float) -> PoseInFrame:
    return PoseInFrame(timestamp=timestamp(stamp_ns), frame_id=frame_id,
                       pose=Pose(position=Vector3(x=x, y=y, z=0.0), orientation=_yaw_quaternion(yaw)))


class FoxgloveView:
    """Turns bus messages into the derived channels; remembers the routes' last points."""

    def __init__(self, min_step_m: float = 0.05) -> None:
        self.min_step_m = min_step_m
        self._last: dict[str, tuple[float, float]] = {}
        self._segments = 0

    def items(self, key: str, message: Message, log_time_ns: int) -> list[Item]:
        out: list[tuple[str, Any]] = []
        if isinstance(message, TargetTrack):
            out.append((f"{key}/annotations", track_annotations(message)))
        elif isinstance(message, RobotPose):
            out.append((f"{key}/pose", pose_in_frame(message.stamp_ns, message.frame_id, message.x, message.y,
                                                     message.yaw)))
            child = "base_link" if message.source != "odometry" else "base_link_odom"
            out.append((TF_TOPIC, FrameTransform(
                timestamp=timestamp(message.stamp_ns), parent_frame_id=message.frame_id, child_frame_id=child,
                translation=Vector3(x=message.x, y=message.y, z=0.0), rotation=_yaw_quaternion(message.yaw))))
            if message.source != "odometry":
                out += self._route("robot", message.frame_id, message.stamp_ns, message.x, message.y)
        elif isinstance(message, TargetPose):
            out.append((f"{key}/pose", pose_in_frame(message.stamp_ns, message.frame_id, message.map_x,
                                                     message.map_y, 0.0)))
            if message.pl == 0:
                out += self._route("person", message.frame_id, message.stamp_ns, message.map_x, message.map_y)
        return [Item(topic, type(m).get_schema().name, m, log_time_ns) for topic, m in out]

    def _route(self, name: str, frame_id: str, stamp_ns: int, x: float, y: float) -> list[tuple[str, Any]]:
        if not (math.isfinite(x) and math.isfinite(y)):
            return []
        last = self._last.get(name)
        if last is not None and math.hypot(x - last[0], y - last[1]) < self.min_step_m:
            return []
        self._last[name] = (x, y)
        if last is None:
            return []
        self._segments += 1
        line = LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=0.05,
                             points=[Point3(x=last[0], y=last[1], z=0.0), Point3(x=x, y=y, z=0.0)],
                             color=_color(ROUTE_COLORS[name]))
        entity = SceneEntity(timestamp=timestamp(stamp_ns), frame_id=frame_id, id=f"{name}-route-{self._segments}",
                             lines=[line])
        return [(ROUTES_TOPIC, SceneUpdate(entities=[entity]))]
