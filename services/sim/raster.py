"""Vectorised ray casting of one primitive into z-buffered colour/depth/id buffers.

Every primitive is cast only inside its screen rectangle. The ray through pixel (u, v) is
``d = x_c*xn[u] + y_c*yn[v] + z_c`` (world frame, camera depth 1), so any dot product of a fixed
vector with ``d`` is an outer sum ``p*xn[u] + q*yn[v] + r`` and the ray parameter ``t`` is the
camera depth. Planes/quads, elliptic cylinders (any axis) and ellipsoids are supported; the
caller supplies a colour function of surface coordinates.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from services.sim.camera_view import CameraView

Rect = tuple[int, int, int, int]
_CUBE = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], np.float64)
Colourer = Callable[["SurfaceHit"], np.ndarray]
"""Given the surface coordinates of the visible pixels, returns their packed colours (N,) uint32
(see ``services.sim.textures.pack_rgb``)."""


@dataclass
class Buffers:
    """Render targets. ``ids``: -1 = scenery, k >= 0 = person k. ``silhouette``: the pixels the
    tracked person would cover with nothing in front (for the visible fraction)."""

    depth: np.ndarray       # (H, W) float32 metres, inf = nothing
    rgb: np.ndarray         # (H, W) uint32 packed R, G, B, A bytes
    ids: np.ndarray         # (H, W) int16
    silhouette: np.ndarray  # (H, W) bool

    @classmethod
    def empty(cls, height: int, width: int) -> Buffers:
        return cls(np.full((height, width), np.inf, np.float32), np.zeros((height, width), '<u4'),
                   np.full((height, width), -1, np.int16), np.zeros((height, width), bool))


@dataclass
class SurfaceHit:
    """Surface coordinates over a primitive's screen rectangle (2-D arrays of the rectangle's
    shape; only the pixels the primitive won are kept, the rest may hold any value, even NaN)."""

    q: tuple[np.ndarray, ...]   # local coordinates (unit-scaled for curved primitives)
    shade: np.ndarray | float   # light factor (float32 per pixel, or one value)


def _outer(view: CameraView, direction: np.ndarray, rect: Rect) -> np.ndarray:
    u0, v0, u1, v1 = rect
    p, q, r = view.ray_terms(direction)
    return (np.float32(p) * view.xn[u0:u1])[None, :] + (np.float32(q) * view.yn[v0:v1] + np.float32(r))[:, None]


_CONSTANTS: dict[int, np.ndarray] = {}


def _constant(ident: int, shape: tuple[int, int]) -> np.ndarray:
    """A read-only int16 array of ``ident`` of at least ``shape`` (cut from a cached block)."""
    block = _CONSTANTS.get(ident)
    if block is None or block.shape[0] < shape[0] or block.shape[1] < shape[1]:
        block = np.full((max(shape[0], 480), max(shape[1], 640)), ident, np.int16)
        block.flags.writeable = False
        _CONSTANTS[ident] = block
    return block[:shape[0], :shape[1]]


def _commit(buf: Buffers, rect: Rect, t: np.ndarray, mask: np.ndarray, ident: int,
            silhouette: bool) -> np.ndarray | None:
    """Z-test ``t`` where ``mask``; write depth/id; return the winning mask (None if empty)."""
    u0, v0, u1, v1 = rect
    if silhouette:
        buf.silhouette[v0:v1, u0:u1] |= mask
    zsub = buf.depth[v0:v1, u0:u1]
    win = mask & (t < zsub)
    if not win.any():
        return None
    mask8 = win.view(np.uint8)
    cv2.copyTo(t, mask8, zsub)        # masked copies in place (much faster than numpy's)
    cv2.copyTo(_constant(ident, t.shape), mask8, buf.ids[v0:v1, u0:u1])
    return win


def _write_colour(buf: Buffers, rect: Rect, win: np.ndarray, colour: np.ndarray) -> None:
    u0, v0, u1, v1 = rect
    cv2.copyTo(colour.view(np.int32), win.view(np.uint8), buf.rgb[v0:v1, u0:u1].view(np.int32))


@dataclass(frozen=True)
class Quad:
    """A parallelogram ``corner + a*edge_s + b*edge_t`` (a, b in [0, 1], edges orthogonal),
    with what the caster needs precomputed (static scenery builds these once)."""

    corner: np.ndarray
    edge_s: np.ndarray
    edge_t: np.ndarray

    @property
    def corners(self) -> np.ndarray:
        c, s, t = self.corner, self.edge_s, self.edge_t
        return np.array([c, c + s, c + t, c + s + t])

    @property
    def normal(self) -> np.ndarray:
        """Unnormalised: edge_s x edge_t."""
        return np.cross(self.edge_s, self.edge_t)


def make_quad(corner: npt.ArrayLike, edge_s: npt.ArrayLike, edge_t: npt.ArrayLike) -> Quad:
    return Quad(*(np.asarray(v, np.float64) for v in (corner, edge_s, edge_t)))


def draw_quad(view: CameraView, buf: Buffers, quad: Quad, colourer: Colourer, shade: float,
              ident: int = -1, corners: np.ndarray | None = None, normal: np.ndarray | None = None) -> None:
    """Cast ``quad``. Surface coordinates passed to the colourer: metres along ``edge_s`` and
    along ``edge_t``. ``corners``/``normal``: the quad's, if the caller has them cached."""
    rect = view.screen_rect(quad.corners if corners is None else corners)
    if rect is None:
        return
    normal = quad.normal if normal is None else normal
    corner, edge_s, edge_t = quad.corner, quad.edge_s, quad.edge_t
    rel = view.origin - corner
    offset = float(-normal @ rel)
    den = _outer(view, normal, rect)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.float32(offset) / den
    len_s2, len_t2 = float(edge_s @ edge_s), float(edge_t @ edge_t)
    a = np.float32(rel @ edge_s / len_s2) + t * _outer(view, edge_s / len_s2, rect)
    b = np.float32(rel @ edge_t / len_t2) + t * _outer(view, edge_t / len_t2, rect)
    mask = (t > view.settings.near_m) & (a >= 0) & (a <= 1) & (b >= 0) & (b <= 1)
    win = _commit(buf, rect, t, mask, ident, False)
    if win is None:
        return
    hit = SurfaceHit((a * np.float32(np.sqrt(len_s2)), b * np.float32(np.sqrt(len_t2))), float(shade))
    with np.errstate(invalid="ignore"):   # NaN outside the quad: cast to int, never used
        _write_colour(buf, rect, win, colourer(hit))


def draw_quadric(view: CameraView, buf: Buffers, centre: np.ndarray, axes: np.ndarray,
                 radii: tuple[float, float, float], colourer: Colourer, light: np.ndarray,
                 cylinder_span: tuple[float, float] | None = None, ident: int = -1,
                 silhouette: bool = False, ambient: float = 0.45) -> None:
    """An ellipsoid (``cylinder_span`` None) or an elliptic cylinder along ``axes[2]``.

    ``axes``: rows are orthonormal local axes (world). ``radii``: semi-axes along them (the third
    is ignored for a cylinder, whose extent along ``axes[2]`` is ``cylinder_span`` metres from
    ``centre``). Surface coordinates: the unit-sphere/unit-circle point (q1, q2, q3) and, for a
    cylinder, q3 is metres along the axis. ``light``: world vector, its length the diffuse gain.
    """
    centre = np.asarray(centre, np.float64)
    r1, r2, r3 = radii
    if cylinder_span is None:
        corners_local = _CUBE * (r1, r2, r3)
    else:
        lo, hi = cylinder_span
        corners_local = _CUBE * (r1, r2, 0.5 * (hi - lo)) + (0.0, 0.0, 0.5 * (hi + lo))
    rect = view.screen_rect(centre + corners_local @ axes)
    if rect is None:
        return
    scaled = axes / np.array([r1, r2, r3 if cylinder_span is None else 1.0])[:, None]
    rel = view.origin - centre
    o = scaled @ rel
    l1 = _outer(view, scaled[0], rect)
    l2 = _outer(view, scaled[1], rect)
    l3 = _outer(view, scaled[2], rect)
    o1, o2, o3 = (np.float32(v) for v in o)
    if cylinder_span is None:
        a = l1 * l1 + l2 * l2 + l3 * l3
        half_b = o1 * l1 + o2 * l2 + o3 * l3
        c = np.float32(o @ o - 1.0)
    else:
        a = l1 * l1 + l2 * l2
        half_b = o1 * l1 + o2 * l2
        c = np.float32(o[0] ** 2 + o[1] ** 2 - 1.0)
    disc = half_b * half_b - a * c
    mask = disc > 0
    if not mask.any():
        return
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (-half_b - np.sqrt(np.maximum(disc, 0))) / a
    mask &= t > view.settings.near_m
    if cylinder_span is not None:
        h = o3 + t * l3
        mask &= (h >= np.float32(cylinder_span[0])) & (h <= np.float32(cylinder_span[1]))
    win = _commit(buf, rect, t, mask, ident, silhouette)
    if win is None:
        return
    q1 = o1 + t * l1
    q2 = o2 + t * l2
    q3 = h if cylinder_span is not None else o3 + t * l3
    # Lambert with the approximate normal q1*e1/r1 + q2*e2/r2 (+ q3*e3/r3), scaled to ~unit.
    mean_r = (r1 + r2) / 2.0 if cylinder_span is not None else (r1 + r2 + r3) / 3.0
    axial_radius = r3 if cylinder_span is None else 1.0
    gains = axes @ np.asarray(light, np.float64) * mean_r / np.array([r1, r2, axial_radius])
    lit = np.float32(gains[0]) * q1 + np.float32(gains[1]) * q2
    if cylinder_span is None:
        lit += np.float32(gains[2]) * q3
    shade = np.float32(ambient) + np.maximum(lit, np.float32(0.0))
    with np.errstate(invalid="ignore"):   # NaN outside the primitive: cast to int, never used
        _write_colour(buf, rect, win, colourer(SurfaceHit((q1, q2, q3), shade)))
