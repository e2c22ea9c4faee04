"""Ground truth of one rendered frame: the target's image box, how much of it is visible, its
depth, and where everybody is.

* ``target_box``: the box of the target's whole body projected into the image (surface points of
  every body part, clipped to the image), so it covers occluded parts too, like OTB boxes. None
  when fewer than ``MIN_VISIBLE_PX`` target pixels are visible.
* ``visible_fraction``: rendered target pixels / pixels the target would cover in this image with
  nothing in front (occlusion only: a target cut by the image border is not "hidden"; one
  entirely outside the image has 0).
* ``target_distance_m``: camera depth (optical-axis Z) of the target's body axis at chest height.
"""

from __future__ import annotations

import math

import numpy as np

from services.sim.body import Part, outline_points
from services.sim.camera_view import CameraView
from services.sim.raster import Buffers
from shared.geometry import wrap_angle
from shared.schemas import Box

MIN_VISIBLE_PX = 30


def projected_box(view: CameraView, parts: list[Part]) -> tuple[float, float, float, float] | None:
    """(x0, y0, x1, y1) of the parts' outline inside the image; a side where the body runs off
    the image is the image border. None if no outline point is in the image."""
    cam = view.to_camera(outline_points(parts))
    cam = cam[cam[:, 2] > view.settings.near_m]
    if len(cam) == 0:
        return None
    uv = view.project(cam)
    width, height = view.settings.width, view.settings.height
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < width) & (uv[:, 1] >= 0) & (uv[:, 1] < height)
    if not inside.any():
        return None
    u, v = uv[inside, 0], uv[inside, 1]
    x0 = 0.0 if (uv[:, 0] < 0).any() else float(u.min())
    y0 = 0.0 if (uv[:, 1] < 0).any() else float(v.min())
    x1 = float(width) if (uv[:, 0] >= width).any() else float(u.max()) + 1.0
    y1 = float(height) if (uv[:, 1] >= height).any() else float(v.max()) + 1.0
    return x0, y0, x1, y1


def target_truth(view: CameraView, buf: Buffers, parts: list[Part], target_index: int,
                 chest_point: np.ndarray) -> tuple[Box | None, float, float | None, int]:
    """(box, visible fraction, distance, visible pixel count) of the target in this frame."""
    visible_px = int(np.count_nonzero(buf.ids == target_index))
    silhouette_px = int(np.count_nonzero(buf.silhouette))
    extent = projected_box(view, parts)
    if extent is None or visible_px < MIN_VISIBLE_PX:
        return None, _fraction(visible_px, silhouette_px), None, visible_px
    x0, y0, x1, y1 = extent
    box = Box(x=x0, y=y0, w=max(x1 - x0, 1.0), h=max(y1 - y0, 1.0))
    depth = float(view.to_camera(chest_point[None, :])[0, 2])
    return box, _fraction(visible_px, silhouette_px), depth, visible_px


def _fraction(visible_px: int, silhouette_px: int) -> float:
    return 0.0 if silhouette_px == 0 else float(min(1.0, visible_px / silhouette_px))


def bearing_and_range(robot_x: float, robot_y: float, robot_yaw: float, x: float, y: float) -> tuple[float, float]:
    """Bearing (rad, CCW from the robot's heading) and distance of a floor point."""
    dx, dy = x - robot_x, y - robot_y
    bearing = wrap_angle(math.atan2(dy, dx) - robot_yaw)
    return bearing, math.hypot(dx, dy)
