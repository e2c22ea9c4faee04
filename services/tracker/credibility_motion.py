"""Motion consistency: the tracked person cannot jump (pure core, beyond the paper).

A look-alike crossing close in front of the robot takes the box over without a low PSR or a
depth step over ``depth_jump_m``: the box's depth falls by ~0.45 m in one frame, which no walking
person (and no base braking at 1 m/s^2) produces in 33 ms. :class:`MotionConsistency` follows the
target with a constant-velocity Kalman filter on its bearing (rad, from the box centre) and its
depth (m, the tracker's robust depth) and tests every new sighting's innovation: beyond
``gate_sigma`` standard deviations on either axis the sighting is *inconsistent*, and the caller
(:class:`services.tracker.credibility.Credibility`) gives PL 1 at once. The process noise is the
relative acceleration that person and robot together can produce (the robot turning and braking
moves her in its frame too).

A second surface much nearer than the target covering part of the box (:func:`foreground_share`,
e.g. a person passing in front) makes the sighting *suspicious*: the tracker does not learn it,
the gate tightens to ``suspicious_gate_sigma`` and the sighting is not folded into the filter
(the prediction stays on her track while the box may be sliding onto him: a depth that falls over
three frames, 0.13 m then 0.25 m, fails the test on the second).

A surface in front that newly covers ``centre_share`` of the box's *central region* (where the
robust depth is read, :func:`central_foreground_share`) makes the sighting inconsistent at once:
the box is being taken over. The robust depth is a median, so it stays hers until he covers half
of that region, and by then the box centre is on him; his near edge can be as little as 0.1 m in
front of her (a look-alike brushing past her), so neither the 0.2 m gap of the suspicion test nor
the depth innovation sees that frame (docs/credibility.md, *the frame the box centre moves onto
him*). "Newly": the share is compared with its least over the last ``centre_window_s`` of
sightings, so something that stays in front of her (a backpack, seen from behind) is not news.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from services.tracker.depth import central_region


class ConsistencySettings(BaseModel):
    """The motion-consistency filter and its tests."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    enabled: bool = Field(default=True, description="test every sighting against a constant-velocity prediction")
    bearing_accel_rps2: float = Field(
        default=8.0, gt=0.0, description="process noise: bearing acceleration (her walking, the robot turning)")
    depth_accel_mps2: float = Field(
        default=3.0, gt=0.0, description="process noise: depth acceleration (her stopping, the robot braking)")
    bearing_noise_rad: float = Field(default=0.02, gt=0.0, description="box-centre bearing noise, rad")
    depth_noise_m: float = Field(default=0.025, gt=0.0, description="robust-depth noise, m")
    gate_sigma: float = Field(
        default=4.0, gt=0.0,
        description="innovation beyond this many sigmas: inconsistent (on her, in the simulator: at most 1.8)")
    suspicious_gate_sigma: float = Field(
        default=3.0, gt=0.0, description="the gate while something nearer overlaps the box")
    settle_frames: int = Field(default=5, ge=1, description="sightings folded in before the test applies")
    max_gap_s: float = Field(default=0.5, gt=0.0, description="sightings further apart restart the filter, s")
    foreground_gap_m: float = Field(
        default=0.2, gt=0.0, description="pixels this much nearer than the target are a surface in front of her")
    foreground_share: float = Field(
        default=0.15, gt=0.0, le=1.0, description="a surface in front covering this share of the box: suspicious")
    centre_gap_m: float = Field(
        default=0.1, gt=0.0,
        description="a reading this much nearer than her depth in the box's central region is a surface in front "
                    "of her (her torso there curves away from the camera; a look-alike brushing past her shows "
                    "his near edge 0.1 m in front of her, under foreground_gap_m)")
    centre_share: float = Field(
        default=0.25, gt=0.0, le=1.0,
        description="a surface in front newly covering this share of the central region: inconsistent, PL 1 at "
                    "once (the box is being taken over; lookalike_crossing seeds 1-6 replayed: 0.25-0.42 on the frame "
                    "the box centre reached him or the one before, 0.03-0.25 on her the frame before; "
                    "docs/credibility.md)")
    centre_window_s: float = Field(
        default=1.0, gt=0.0,
        description="the central share counts above its least over this many seconds of sightings (what stays "
                    "in front of her, a backpack seen from behind, is not an occluder coming in)")


def _near_share(depth: np.ndarray, rows: slice, cols: slice, depth_scale: float, target_depth_m: float,
                gap_m: float, min_m: float) -> float:
    """Share of every other pixel of ``depth[rows, cols]`` reading nearer than ``target_depth_m - gap_m``."""
    metres = depth[rows.start:rows.stop:2, cols.start:cols.stop:2].astype(np.float32) * np.float32(depth_scale)
    near = (metres >= min_m) & (metres < target_depth_m - gap_m)
    return float(np.count_nonzero(near)) / metres.size


def foreground_share(depth: np.ndarray, box: tuple[float, float, float, float], depth_scale: float,
                     target_depth_m: float, gap_m: float, min_m: float = 0.3) -> float:
    """Share of the box's pixels with a reading nearer than ``target_depth_m - gap_m`` (0 without
    a valid target depth)."""
    if not (math.isfinite(target_depth_m) and target_depth_m > 0):
        return 0.0
    x, y, w, h = box
    height, width = depth.shape
    x0, y0 = max(int(x), 0), max(int(y), 0)
    x1, y1 = min(int(math.ceil(x + w)), width), min(int(math.ceil(y + h)), height)
    if x1 <= x0 or y1 <= y0:
        return 0.0
    return _near_share(depth, slice(y0, y1), slice(x0, x1), depth_scale, target_depth_m, gap_m, min_m)


def central_foreground_share(depth: np.ndarray, box: tuple[float, float, float, float], depth_scale: float,
                             target_depth_m: float, gap_m: float, fraction: float, min_m: float = 0.3) -> float:
    """Share of the box's central ``fraction`` (where :func:`services.tracker.depth.target_depth`
    reads her depth) with a reading nearer than ``target_depth_m - gap_m`` (0 without a valid
    target depth)."""
    if not (math.isfinite(target_depth_m) and target_depth_m > 0):
        return 0.0
    region = central_region(box, depth.shape, fraction)
    if region is None:
        return 0.0
    return _near_share(depth, *region, depth_scale, target_depth_m, gap_m, min_m)


@dataclass(frozen=True)
class Sighting:
    """Where the box puts her on this frame: bearing (rad, left positive) and depth (m, <= 0: none),
    the share of the box a nearer surface covers, and the share of its central region one covers
    (:func:`central_foreground_share`)."""

    bearing_rad: float
    depth_m: float
    foreground: float = 0.0
    centre_foreground: float = 0.0


def bearing_of(u: float, cx: float, fx: float) -> float:
    return math.atan2(cx - u, fx)


@dataclass(frozen=True)
class ConsistencyVerdict:
    consistent: bool
    suspicious: bool
    bearing_sigmas: float
    depth_sigmas: float
    centre_rise: float = 0.0
    """the central foreground share above its least over ``centre_window_s``"""


class _Axis:
    """A 1-D constant-velocity Kalman filter (position, velocity)."""

    def __init__(self, position: float, accel: float, noise: float) -> None:
        self.x = np.array([position, 0.0])
        self.p = np.diag([noise * noise, 1.0])
        self.accel, self.noise = accel, noise

    def predict(self, dt: float) -> tuple[float, float]:
        """Predicted position and innovation standard deviation."""
        f = np.array([[1.0, dt], [0.0, 1.0]])
        q = self.accel ** 2 * np.array([[dt ** 4 / 4, dt ** 3 / 2], [dt ** 3 / 2, dt ** 2]])
        self.x = f @ self.x
        self.p = f @ self.p @ f.T + q
        return float(self.x[0]), math.sqrt(float(self.p[0, 0]) + self.noise ** 2)

    def correct(self, z: float) -> None:
        s = self.p[0, 0] + self.noise ** 2
        k = self.p[:, 0] / s
        self.x = self.x + k * (z - self.x[0])
        self.p = self.p - np.outer(k, self.p[0, :])


class MotionConsistency:
    """Fed one sighting per credible frame; :meth:`reset` on every (re-)initialisation and loss."""

    def __init__(self, settings: ConsistencySettings) -> None:
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        self._bearing: _Axis | None = None
        self._depth: _Axis | None = None
        self._stamp_s = 0.0
        self._seen = 0
        self._centre: deque[tuple[float, float]] = deque()

    def check(self, sighting: Sighting, stamp_s: float) -> ConsistencyVerdict:
        """Test the sighting against the prediction; fold it in when consistent."""
        s = self.settings
        suspicious = sighting.foreground >= s.foreground_share
        dt = stamp_s - self._stamp_s
        if self._bearing is None or dt > s.max_gap_s or dt < 0:
            self._start(sighting, stamp_s)
            return ConsistencyVerdict(True, suspicious, 0.0, 0.0)
        rise = self._centre_rise(sighting.centre_foreground, stamp_s)
        gate = s.suspicious_gate_sigma if suspicious else s.gate_sigma
        predicted, sigma = self._bearing.predict(dt)
        bearing_sigmas = abs(sighting.bearing_rad - predicted) / sigma
        depth_sigmas = 0.0
        has_depth = sighting.depth_m > 0
        if has_depth and self._depth is not None:
            predicted, sigma = self._depth.predict(dt)
            depth_sigmas = abs(sighting.depth_m - predicted) / sigma
        consistent = self._seen < s.settle_frames or (bearing_sigmas <= gate and depth_sigmas <= gate
                                                      and rise < s.centre_share)
        if consistent and not (suspicious and self._seen >= s.settle_frames):
            # a suspicious sighting is tested but not believed: the prediction stays on her
            # track, so a box sliding onto someone in front drifts out of the gate frame by frame
            self._bearing.correct(sighting.bearing_rad)
            if has_depth:
                if self._depth is None:
                    self._depth = _Axis(sighting.depth_m, s.depth_accel_mps2, s.depth_noise_m)
                else:
                    self._depth.correct(sighting.depth_m)
            self._seen += 1
        self._stamp_s = stamp_s   # predicted to this frame either way
        return ConsistencyVerdict(consistent, suspicious, bearing_sigmas, depth_sigmas, rise)

    def _centre_rise(self, share: float, stamp_s: float) -> float:
        """``share`` above the least central share of the sightings of the last ``centre_window_s``
        (then remembered itself)."""
        window = self._centre
        while window and window[0][0] < stamp_s - self.settings.centre_window_s:
            window.popleft()
        rise = share - min((v for _, v in window), default=share)
        window.append((stamp_s, share))
        return rise

    def _start(self, sighting: Sighting, stamp_s: float) -> None:
        s = self.settings
        self._bearing = _Axis(sighting.bearing_rad, s.bearing_accel_rps2, s.bearing_noise_rad)
        self._depth = _Axis(sighting.depth_m, s.depth_accel_mps2, s.depth_noise_m) if sighting.depth_m > 0 else None
        self._stamp_s = stamp_s
        self._seen = 1
        self._centre = deque([(stamp_s, sighting.centre_foreground)])
