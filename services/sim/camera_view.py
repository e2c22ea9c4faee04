"""The simulated RGB-D camera: intrinsics, mounting on the robot, and per-frame ray geometry.

Frames: world/map is z-up (REP-103); the camera frame is OpenCV's (x right, y down, z forward).
The camera has no roll, so the world-z component of a pixel ray depends on the image row only and
every other world component of a ray is ``a[u] + b[v]`` (an outer sum). The rasteriser exploits
this: a ray parameter ``t`` along ``x_c*xn + y_c*yn + z_c`` is exactly the camera depth (z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from shared.geometry import CameraMount
from shared.schemas import CameraIntrinsics


class CameraSettings(BaseModel):
    """Kinect-like RGB-D camera and how it sits on the robot."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    width: int = Field(default=640, gt=0, description="image width, px")
    height: int = Field(default=480, gt=0, description="image height, px")
    fx: float = Field(default=575.0, gt=0, description="focal length x, px")
    fy: float = Field(default=575.0, gt=0, description="focal length y, px")
    cx: float = Field(default=319.5, description="principal point x, px")
    cy: float = Field(default=239.5, description="principal point y, px")
    mount_height_m: float = Field(default=1.2, gt=0, description="optical centre above the floor")
    mount_forward_m: float = Field(default=0.1, description="optical centre ahead of the base centre")
    pitch_deg: float = Field(default=10.0, ge=-45, le=45, description="tilt, positive looks up")
    near_m: float = Field(default=0.05, gt=0, description="near clipping distance of the renderer")

    def intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics(fx=self.fx, fy=self.fy, cx=self.cx, cy=self.cy,
                                width=self.width, height=self.height, depth_scale=0.001)

    def mount(self) -> CameraMount:
        """This camera in the shared model; the one place the simulator's upward pitch is turned
        into REP-103's (positive looks down)."""
        return CameraMount(height_m=self.mount_height_m, pitch_rad=-math.radians(self.pitch_deg),
                           forward_m=self.mount_forward_m, left_m=0.0)


@dataclass(frozen=True)
class CameraView:
    """The camera at one instant: optical centre and axes in the world frame."""

    settings: CameraSettings
    origin: np.ndarray   # (3,) optical centre, world
    x_axis: np.ndarray   # (3,) image right, world
    y_axis: np.ndarray   # (3,) image down, world
    z_axis: np.ndarray   # (3,) optical axis, world
    xn: np.ndarray       # (W,) float32 (u - cx) / fx
    yn: np.ndarray       # (H,) float32 (v - cy) / fy
    rotation: np.ndarray  # (3, 3) rows: x_axis, y_axis, z_axis (world -> camera)

    @classmethod
    def from_robot(cls, settings: CameraSettings, x: float, y: float, yaw: float,
                   grid: tuple[np.ndarray, np.ndarray]) -> CameraView:
        """The camera of a robot at (x, y, yaw); ``grid`` from :func:`normalised_grid`.

        The optical axes come from the shared camera model (``shared.geometry.CameraMount``),
        turned by the robot's yaw, so the simulator renders with the geometry motion and pose use.
        """
        mount = settings.mount()
        cos_y, sin_y = math.cos(yaw), math.sin(yaw)
        yaw_rotation = np.array([[cos_y, -sin_y, 0.0], [sin_y, cos_y, 0.0], [0.0, 0.0, 1.0]])
        axes = yaw_rotation @ mount.rotation()  # columns: optical x, y, z in the world
        origin = np.array([x, y, 0.0]) + yaw_rotation @ mount.translation()
        x_axis, y_axis, z_axis = axes[:, 0].copy(), axes[:, 1].copy(), axes[:, 2].copy()
        return cls(settings, origin, x_axis, y_axis, z_axis, grid[0], grid[1], axes.T.copy())

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) -> camera-frame points (N, 3)."""
        return (np.asarray(points, dtype=np.float64) - self.origin) @ self.rotation.T

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """Camera-frame points (N, 3) with z > 0 -> pixel coordinates (N, 2)."""
        s = self.settings
        return points_cam[:, :2] / points_cam[:, 2:3] * (s.fx, s.fy) + (s.cx, s.cy)

    def ray_terms(self, direction: np.ndarray) -> tuple[float, float, float]:
        """(p, q, r) such that ``direction . ray(u, v) = p*xn[u] + q*yn[v] + r``."""
        p, q, r = (self.rotation @ np.asarray(direction, dtype=np.float64)).tolist()
        return p, q, r

    def screen_rect(self, points_world: np.ndarray) -> tuple[int, int, int, int] | None:
        """Pixel rectangle (u0, v0, u1, v1), exclusive end, covering the convex hull of the points.

        Points behind the near plane are replaced by the hull's intersections with it, so the
        rectangle is exact for convex bodies that cross the camera plane. None if nothing is in
        front of the camera or the rectangle misses the image.
        """
        s = self.settings
        cam = self.to_camera(points_world)
        front = cam[:, 2] >= s.near_m
        count = int(np.count_nonzero(front))
        if count == 0:
            return None
        pts = cam if count == len(cam) else cam[front]
        if count < len(cam):
            a, b = cam[front], cam[~front]
            pa = np.repeat(a, len(b), axis=0)
            pb = np.tile(b, (len(a), 1))
            k = (pa[:, 2] - s.near_m) / (pa[:, 2] - pb[:, 2])
            pts = np.vstack([pts, pa + (pb - pa) * k[:, None]])
        uv = self.project(pts)
        (lo_u, lo_v), (hi_u, hi_v) = uv.min(axis=0).tolist(), uv.max(axis=0).tolist()
        u0, v0 = max(0, math.floor(lo_u)), max(0, math.floor(lo_v))
        u1, v1 = min(s.width, math.ceil(hi_u) + 1), min(s.height, math.ceil(hi_v) + 1)
        if u0 >= u1 or v0 >= v1:
            return None
        return u0, v0, u1, v1


def normalised_grid(settings: CameraSettings) -> tuple[np.ndarray, np.ndarray]:
    """Per-column ``(u - cx)/fx`` and per-row ``(v - cy)/fy`` (float32), computed once."""
    xn = ((np.arange(settings.width, dtype=np.float64) - settings.cx) / settings.fx).astype(np.float32)
    yn = ((np.arange(settings.height, dtype=np.float64) - settings.cy) / settings.fy).astype(np.float32)
    return xn, yn
