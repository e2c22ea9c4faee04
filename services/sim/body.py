"""A simulated person's looks and body parts (legs, hips, torso, shoulders, arms, neck, head).

Every part is an ellipsoid or an elliptic cylinder (see ``services.sim.raster``). The head wears
a real face photo on its front hemisphere (orthographic projection, fading into hair at the sides)
and hair everywhere else, so a face detector fires only when the person faces the camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from services.sim.raster import Colourer, SurfaceHit
from services.sim.textures import RGB, Texture, TextureSpec, make_texture, shade_levels, shaded_table
from services.sim.walking import BodyState

FACES_DIR = Path(__file__).parent / "assets" / "faces"


class Appearance(BaseModel):
    """What a person looks like."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    face: str = Field(default="astronaut", description="face photo in assets/faces/<face>.png")
    height_scale: float = Field(default=1.0, gt=0.5, lt=1.5, description="1.0 = 1.73 m tall")
    skin: RGB = Field(default=(214, 170, 140), description="skin colour (neck, hands)")
    hair: RGB = Field(default=(110, 80, 50), description="hair colour")
    shirt: TextureSpec = Field(default=TextureSpec(pattern="stripes", colour=(200, 40, 40),
                                                   colour2=(235, 235, 225), period_m=0.09))
    trousers: TextureSpec = Field(default=TextureSpec(pattern="denim", colour=(45, 60, 105)))
    shoes: RGB = Field(default=(35, 30, 30), description="shoe colour")


@lru_cache(maxsize=8)
def load_face(name: str) -> np.ndarray:
    """Face photo as float32 RGB (H, W, 3)."""
    path = FACES_DIR / f"{name}.png"
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise FileNotFoundError(f"face asset {path} is missing")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB).astype(np.float32)


@dataclass(frozen=True)
class Part:
    """One primitive of a body, ready for :func:`services.sim.raster.draw_quadric`."""

    centre: np.ndarray
    axes: np.ndarray                      # rows: local x, y, z (world)
    radii: tuple[float, float, float]
    span: tuple[float, float] | None      # cylinder extent along axes[2], None = ellipsoid
    colourer: Colourer


class Dresser:
    """Textures and colourers of one person, built once."""

    def __init__(self, looks: Appearance, rng: np.random.Generator) -> None:
        self.looks = looks
        self.shirt = make_texture(looks.shirt, rng)
        self.trousers = make_texture(looks.trousers, rng)
        r, g, b = (int(c * 0.6) for c in looks.hair)
        self.hair = make_texture(TextureSpec(pattern="hair", colour=looks.hair,
                                             colour2=(r, g, b), noise=6.0), rng)
        face = load_face(looks.face)
        self.face_size = face.shape[:2]
        self.face = shaded_table(face.reshape(-1, 3))
        self.skin = shaded_table(np.array([looks.skin], np.float32))
        self.shoes = shaded_table(np.array([looks.shoes], np.float32))

    def cloth(self, texture: Texture, radius: float, end_colour: np.ndarray | None = None,
              end_from: float = math.inf, axial_scale: float = 1.0) -> Colourer:
        """Texture on a cylinder (``axial_scale`` 1: q3 is metres) or an ellipsoid (``axial_scale``
        = its vertical semi-axis); pixels beyond ``end_from`` along the axis (hands, shoes) get
        ``end_colour``."""
        def colour(hit: SurfaceHit) -> np.ndarray:
            q1, q2, q3 = hit.q
            rgb = texture.sample(q2 * np.float32(radius), q3 * np.float32(axial_scale), hit.shade)
            if end_colour is not None:
                end = np.take(end_colour, shade_levels(hit.shade), mode="clip")
                rgb = np.where(q3 > end_from, end, rgb)
            return rgb
        return colour

    def flat(self, table: np.ndarray) -> Colourer:
        """One colour (a :func:`shaded_table` of one entry), shaded."""
        def colour(hit: SurfaceHit) -> np.ndarray:
            return np.take(table, shade_levels(hit.shade), mode="clip")
        return colour

    def head(self, hit: SurfaceHit) -> np.ndarray:
        """Face photo on the front (q1 > 0), hair elsewhere; the face is lit softly."""
        q1, q2, q3 = hit.q
        h, w = self.face_size
        soft = np.float32(0.55) + np.float32(0.5) * hit.shade
        hair = self.hair.sample(q2 * np.float32(0.08), q3 * np.float32(0.12), hit.shade)
        col = np.clip((0.5 + 0.5 * q2) * (w - 1) + 0.5, 0, w - 1).astype(np.int32)
        row = np.clip((0.5 - 0.5 * q3) * (h - 1) + 0.5, 0, h - 1).astype(np.int32)
        face = np.take(self.face, row * w + col + shade_levels(soft) * (h * w), mode="clip")
        return np.where(q1 > np.float32(0.4), face, hair)


def body_parts(state: BodyState, dresser: Dresser) -> list[Part]:
    """The primitives of a person in ``state``."""
    k = dresser.looks.height_scale
    c, s = math.cos(state.yaw), math.sin(state.yaw)
    fwd, left, up = np.array([c, s, 0.0]), np.array([-s, c, 0.0]), np.array([0.0, 0.0, 1.0])
    base = np.array([state.x, state.y, 0.0])
    upright = np.stack([fwd, left, up])
    leg_len, hip_stand = 0.84 * k, 0.90 * k
    hip_z = hip_stand - 0.42 * k * state.squat
    squat_tilt = math.acos(min(1.0, (hip_z - 0.05 * k) / leg_len))
    swing = 0.38 * state.swing * math.sin(state.gait_phase)
    parts: list[Part] = []

    def limb(root: np.ndarray, angle: float, length: float, radius: float, colourer: Colourer) -> None:
        axis = -math.cos(angle) * up + math.sin(angle) * fwd   # from the joint downwards
        side = np.cross(left, axis)
        parts.append(Part(root, np.stack([side, left, axis]), (radius, radius, 0.0), (0.0, length), colourer))

    shoe_from = leg_len - 0.09 * k
    for sign in (1.0, -1.0):
        hip = base + sign * 0.09 * k * left + hip_z * up
        limb(hip, sign * swing + squat_tilt, leg_len, 0.065 * k,
             dresser.cloth(dresser.trousers, 0.065 * k, dresser.shoes, shoe_from))
    parts.append(Part(base + (hip_z + 0.02 * k) * up, upright, (0.12 * k, 0.17 * k, 0.08 * k), None,
                      dresser.cloth(dresser.trousers, 0.17 * k, axial_scale=0.08 * k)))
    lean = 0.35 * state.squat
    torso_axis = math.cos(lean) * up + math.sin(lean) * fwd
    torso_axes = np.stack([np.cross(left, torso_axis), left, torso_axis])
    torso_len = 0.50 * k
    hip_centre = base + hip_z * up
    parts.append(Part(hip_centre, torso_axes, (0.11 * k, 0.175 * k, 0.0), (0.0, torso_len),
                      dresser.cloth(dresser.shirt, 0.175 * k)))
    shoulder = hip_centre + torso_len * torso_axis
    parts.append(Part(shoulder, torso_axes, (0.115 * k, 0.20 * k, 0.07 * k), None,
                      dresser.cloth(dresser.shirt, 0.20 * k, axial_scale=0.07 * k)))
    arm_len = 0.62 * k
    for sign in (1.0, -1.0):
        root = shoulder + sign * 0.215 * k * left - 0.02 * k * up
        limb(root, -sign * 0.7 * swing + 0.6 * state.squat, arm_len, 0.045 * k,
             dresser.cloth(dresser.shirt, 0.045 * k, dresser.skin, arm_len - 0.08 * k))
    neck = (0.05 * k, 0.05 * k, 0.0)
    parts.append(Part(shoulder, torso_axes, neck, (0.0, 0.10 * k), dresser.flat(dresser.skin)))
    head_centre = shoulder + 0.19 * k * torso_axis
    parts.append(Part(head_centre, torso_axes, (0.10 * k, 0.08 * k, 0.115 * k), None, dresser.head))
    return parts


def outline_points(parts: list[Part], samples: int = 16, spacing_m: float = 0.08) -> np.ndarray:
    """Points on the surface of every part (rings every ``spacing_m`` along cylinders, three
    great ellipses of ellipsoids) for projecting a person's image box without rendering."""
    angle = np.linspace(0.0, 2 * math.pi, samples, endpoint=False)
    ring = np.stack([np.cos(angle), np.sin(angle), np.zeros_like(angle)], axis=1)
    pts = []
    for part in parts:
        r1, r2, r3 = part.radii
        if part.span is None:
            local = np.vstack([ring * [r1, r2, 0], ring[:, [0, 2, 1]] * [r1, 0, r3],
                               ring[:, [2, 0, 1]] * [0, r2, r3]])
        else:
            count = max(2, int(math.ceil((part.span[1] - part.span[0]) / spacing_m)) + 1)
            heights = np.linspace(part.span[0], part.span[1], count)
            local = np.vstack([ring * [r1, r2, 0] + [0, 0, h] for h in heights])
        pts.append(part.centre + local @ part.axes)
    return np.vstack(pts)
