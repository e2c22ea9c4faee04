"""Render the world and the people seen by the robot's camera into z-buffered buffers.

Floor and ceiling are one full-frame pass (their ray parameter depends on the row only); walls,
box faces, pillars and body parts are cast inside their screen rectangles. The static scenery can
be cast at a reduced resolution (``static_scale``) and upsampled, which keeps the frame rate
high; people are always cast at full resolution so faces keep their detail.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from services.sim.body import Part
from services.sim.camera_view import CameraSettings, CameraView, normalised_grid
from services.sim.raster import Buffers, SurfaceHit, draw_quad, draw_quadric, make_quad
from services.sim.textures import MAX_SHADE, SHADE_LEVELS, Texture, TextureSpec, make_texture
from services.sim.world import WorldMap

LIGHT = np.array([0.35, 0.25, 0.90]) / np.linalg.norm([0.35, 0.25, 0.90])
"""Direction towards the main (ceiling) light, world frame."""
MAX_RANGE_M = 60.0


@dataclass(frozen=True)
class PersonToDraw:
    index: int
    parts: list[Part]
    is_target: bool


def _plain(texture: Texture, shade: float) -> Callable[[SurfaceHit], np.ndarray]:
    def colour(hit: SurfaceHit) -> np.ndarray:
        return texture.sample(hit.q[0], hit.q[1], shade)
    return colour


def _wrapped(texture: Texture, radius: float) -> Callable[[SurfaceHit], np.ndarray]:
    def colour(hit: SurfaceHit) -> np.ndarray:
        return texture.sample(hit.q[1] * np.float32(radius), hit.q[2], hit.shade)
    return colour


class Renderer:
    """Owns the textures of one world and the per-pixel ray tables of one camera."""

    def __init__(self, world: WorldMap, camera: CameraSettings, rng: np.random.Generator,
                 static_scale: int = 2) -> None:
        self.world = world
        self.camera = camera
        self.static_scale = static_scale
        self.grid = normalised_grid(camera)
        small = camera.model_copy(update={
            "width": camera.width // static_scale, "height": camera.height // static_scale,
            "fx": camera.fx / static_scale, "fy": camera.fy / static_scale,
            "cx": (camera.cx + 0.5) / static_scale - 0.5, "cy": (camera.cy + 0.5) / static_scale - 0.5})
        self.small_camera = small
        self.small_grid = normalised_grid(small)
        # Ordered dither of the floor/ceiling light falloff (hides the quantised shade levels).
        bayer = np.array([[0, 8, 2, 10], [12, 4, 14, 6], [3, 11, 1, 9], [15, 7, 13, 5]], np.float32) / 16 - 0.5
        reps = (small.height // 4 + 1, small.width // 4 + 1)
        step = np.float32(MAX_SHADE / (SHADE_LEVELS - 1))
        self.dither = np.tile(bayer, reps)[:small.height, :small.width] * step
        cache: dict[TextureSpec, Texture] = {}

        def texture(spec: TextureSpec) -> Texture:   # surfaces that look alike share one tile
            if spec not in cache:
                cache[spec] = make_texture(spec, rng)
            return cache[spec]

        self.floor = make_texture(world.floor, rng, side=256)
        self.ceiling = texture(world.ceiling.texture)
        self.walls = [texture(w.texture) for w in world.walls]
        self.pillars = [texture(p.texture) for p in world.pillars]
        self.boxes = [texture(b.texture) for b in world.boxes]
        self.quads = self._static_quads()

    def views(self, x: float, y: float, yaw: float) -> tuple[CameraView, CameraView]:
        """Full-resolution and static-resolution views of the camera of a robot at (x, y, yaw)."""
        return (CameraView.from_robot(self.camera, x, y, yaw, self.grid),
                CameraView.from_robot(self.small_camera, x, y, yaw, self.small_grid))

    def render(self, x: float, y: float, yaw: float, people: list[PersonToDraw]) -> tuple[Buffers, CameraView]:
        view, small_view = self.views(x, y, yaw)
        static = Buffers.empty(self.small_camera.height, self.small_camera.width)
        self._floor_and_ceiling(small_view, static)
        self._scenery(small_view, static)
        if self.static_scale == 1:
            buf = static
        else:
            size = (self.camera.width, self.camera.height)
            rgba = static.rgb.view(np.uint8).reshape(static.rgb.shape + (4,))
            rgb = cv2.resize(rgba, size, interpolation=cv2.INTER_LINEAR).view("<u4")[:, :, 0]
            buf = Buffers(cv2.resize(static.depth, size, interpolation=cv2.INTER_NEAREST), rgb,
                          np.full((size[1], size[0]), -1, np.int16), np.zeros((size[1], size[0]), bool))
        for person in people:
            for part in person.parts:
                to_camera = view.origin - part.centre
                to_camera /= max(float(np.linalg.norm(to_camera)), 1e-6)
                draw_quadric(view, buf, part.centre, part.axes, part.radii, part.colourer,
                             0.35 * LIGHT + 0.4 * to_camera, part.span, person.index, person.is_target)
        return buf, view

    def _floor_and_ceiling(self, view: CameraView, buf: Buffers) -> None:
        ox, oy, oz = view.origin
        dz = (view.y_axis[2] * view.yn + view.z_axis[2]).astype(np.float32)
        ceiling_z = self.world.ceiling.height_m
        with np.errstate(divide="ignore"):
            t_row = np.where(dz < 0, -oz / dz, np.where(dz > 0, (ceiling_z - oz) / dz, MAX_RANGE_M))
        t_row = np.minimum(t_row, MAX_RANGE_M).astype(np.float32)
        buf.depth[:] = t_row[:, None]
        split = int(np.searchsorted(-dz, 0.0))   # rows above: ceiling; below: floor
        for rows, texture, gain in ((slice(0, split), self.ceiling, 0.95), (slice(split, None), self.floor, 1.0)):
            t = t_row[rows]
            if t.size == 0:
                continue
            yn = view.yn[rows]
            hx = (t * view.x_axis[0])[:, None] * view.xn + (ox + t * (view.y_axis[0] * yn + view.z_axis[0]))[:, None]
            hy = (t * view.x_axis[1])[:, None] * view.xn + (oy + t * (view.y_axis[1] * yn + view.z_axis[1]))[:, None]
            falloff = (gain / (1.0 + 0.04 * t)).astype(np.float32)
            buf.rgb[rows] = texture.sample(hx, hy, falloff[:, None] + self.dither[rows])

    def _scenery(self, view: CameraView, buf: Buffers) -> None:
        for quad, corners, normal, colourer, shade, one_sided in self.quads:
            if one_sided and float(normal @ (view.origin - quad.corner)) <= 0:
                continue   # back face of a box
            draw_quad(view, buf, quad, colourer, shade, corners=corners, normal=normal)
        for pillar, texture in zip(self.world.pillars, self.pillars):
            centre = np.array([pillar.at[0], pillar.at[1], 0.0])
            to_camera = view.origin - centre
            to_camera[2] = 0.0
            to_camera /= max(float(np.linalg.norm(to_camera)), 1e-6)
            top = pillar.height_m
            if top >= self.world.ceiling.height_m:
                top += 0.05   # into the ceiling: no seam
            draw_quadric(view, buf, centre, np.eye(3), (pillar.radius_m, pillar.radius_m, 0.0),
                         _wrapped(texture, pillar.radius_m), 0.3 * LIGHT + 0.35 * to_camera,
                         (0.0, top), ambient=0.5)

    def _static_quads(self) -> list:
        """(quad, corners, normal, colourer, shade, one-sided) of every wall and box face."""
        quads = []
        for wall, texture in zip(self.world.walls, self.walls):
            start = np.array([wall.start[0], wall.start[1], wall.base_m])
            edge = np.array([wall.end[0] - wall.start[0], wall.end[1] - wall.start[1], 0.0])
            normal = np.array([-edge[1], edge[0], 0.0]) / max(wall.length, 1e-9)
            shade = 0.7 + 0.3 * abs(float(normal @ LIGHT)) / max(float(np.hypot(*LIGHT[:2])), 1e-6)
            quad = make_quad(start, edge, [0.0, 0.0, wall.height_m - wall.base_m])
            quads.append((quad, quad.corners, quad.normal, _plain(texture, shade), shade, False))
        for box, texture in zip(self.world.boxes, self.boxes):
            for corner, edge_s, edge_t, normal in self.world.box_faces(box):
                shade = 0.6 + 0.4 * max(0.0, float(normal @ LIGHT))
                quad = make_quad(corner, edge_s, edge_t)
                quads.append((quad, quad.corners, quad.normal, _plain(texture, shade), shade, True))
        return quads


def horizontal_fov(camera: CameraSettings) -> float:
    """Horizontal field of view, radians."""
    return 2.0 * math.atan2(camera.width / 2.0, camera.fx)
