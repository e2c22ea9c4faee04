"""Per-frame tracking logic: ECO-HC + credibility + high-confidence update (paper III-B, III-C).

Pure (no I/O): the bus adapter (``services.tracker.service``) and the offline experiments drive
the same :class:`Following`. Each frame the tracker localises the target without touching its
model, the credibility core judges the response map and the target depth, and only then is the
model allowed to learn -- while PL = 0 when ``high_confidence_update`` is on, always when it is
off (the paper's Fig. 11, where the model drifts onto the background during a long absence).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from services.tracker.cores import DEFAULT_TRACKER, check_tracker, tracker_factory
from services.tracker.credibility import Assessment, Credibility
from services.tracker.credibility_motion import Sighting, bearing_of, central_foreground_share, foreground_share
from services.tracker.credibility_settings import CredibilitySettings
from services.tracker.depth import INVALID_DEPTH, target_depth
from services.tracker.psr import psr
from shared.schemas import Box, TargetTrack

DEFAULT_TAN_HALF_FOV = 0.5543
"""tan(29 deg): a 58-degree horizontal field of view when the caller gives no intrinsics."""

BoxXYWH = tuple[float, float, float, float]


class TrackOutput(Protocol):
    """What the tracker core returns from ``track`` (``services.tracker.eco.TrackResult``)."""

    @property
    def box(self) -> BoxXYWH: ...

    @property
    def response(self) -> np.ndarray: ...


class TrackerCore(Protocol):
    """What :class:`Following` calls on a tracker core (``services.tracker.eco.EcoTracker`` is one).

    Cores are registered by name in ``services.tracker.cores.TRACKERS``.
    """

    def initialize(self, image: np.ndarray, box: BoxXYWH) -> None:
        """Start on the (x, y, w, h) box of ``image``; raise ValueError for an unusable one."""
        ...

    def track(self, image: np.ndarray, estimate_scale: bool = True) -> TrackOutput:
        """Localise the target without learning; ``estimate_scale=False`` keeps the box size."""
        ...

    def learn(self) -> object:
        """Let the last tracked frame update the model (what it returns is not used here)."""
        ...


class FollowingSettings(BaseModel):
    """Settings of the per-frame logic (the tracker core has its own ``EcoSettings``)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    tracker: str = Field(
        default=DEFAULT_TRACKER,
        description="the tracker core, by name (services.tracker.cores.TRACKERS: eco = ECO-HC)",
    )
    credibility: CredibilitySettings = Field(
        default_factory=CredibilitySettings, description="PSR / PSR_Aver / depth / PL constants",
        json_schema_extra={"cli": "flatten"},
    )
    high_confidence_update: bool = Field(
        default=True,
        description="learn only while PL = 0 (paper III-C); False learns on every frame (Fig. 11)",
    )
    learn_on_low_psr: bool = Field(
        default=False,
        description="with the high-confidence update on, also learn on frames whose PSR is below "
        "PSR_Aver*w_min while PL is still 0 (the paper's literal rule). Off: such frames are held "
        "back too -- with depth, a stable depth keeps PL at 0 through an occlusion that starts at the "
        "box edge, and learning those frames lets the model adopt the occluder (docs/credibility.md)",
    )
    learn_on_invalid_depth: bool = Field(
        default=False,
        description="with the high-confidence update on, also learn on PL 0 frames whose box has no valid "
        "depth (-1: too few usable pixels in its centre -- nearer than depth.min_m, beyond depth.max_m, "
        "no reading) although the source supplies depth. Off: such frames are not high confidence and are "
        "held back; PL is left as it is (beyond the range she may still be the one in the box). Session 11, "
        "passer_between seed 1: the frame the passer stepped in front (nearer than the sensor reads, 91 % of "
        "the box centre without a reading) had a PSR just above PSR_Aver*w_min (16.1 against 15.4) and was "
        "learned (docs/credibility.md). RGB-only sources (no depth at all) are not affected",
    )

    @field_validator("tracker")
    @classmethod
    def _registered(cls, name: str) -> str:
        return check_tracker(name)


class FrameVerdict(BaseModel):
    """The result of one frame, everything a ``TargetTrack`` needs except bus bookkeeping."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    track_id: int
    box: BoxXYWH
    depth_m: float = Field(description="target depth, -1 when invalid or the source has no depth")
    assessment: Assessment
    learned: bool

    @property
    def center(self) -> tuple[float, float]:
        x, y, w, h = self.box
        return (x + w / 2.0, y + h / 2.0)

    def to_track(self, *, stamp_ns: int, seq: int, frame_seq: int, latency_ms: float,
                 frame_id: str = "camera") -> TargetTrack:
        """The bus message for this verdict (``stamp_ns`` and ``frame_seq`` are the frame's)."""
        x, y, w, h = self.box
        return TargetTrack(
            stamp_ns=stamp_ns, seq=seq, frame_id=frame_id, frame_seq=frame_seq,
            track_id=self.track_id, box=Box(x=x, y=y, w=w, h=h), center=self.center,
            depth_m=self.depth_m, psr=self.assessment.psr, psr_aver=self.assessment.psr_aver,
            pl=self.assessment.pl, learned=self.learned, latency_ms=latency_ms,
        )


def _floats(box: BoxXYWH) -> BoxXYWH:
    """The box as plain floats (a core may hand back numpy scalars)."""
    x, y, w, h = (float(v) for v in box)
    return (x, y, w, h)


class NotInitialised(RuntimeError):
    """``step`` was called before any ``start``."""


class Following:
    """One target followed through frames; (re-)initialised by :meth:`start`."""

    def __init__(self, settings: FollowingSettings,
                 make_tracker: Callable[[], TrackerCore] | None = None) -> None:
        """``make_tracker`` builds a fresh core; by default the one ``settings.tracker`` names."""
        self.settings = settings
        self._make_tracker = tracker_factory(settings.tracker) if make_tracker is None else make_tracker
        self._tracker: TrackerCore | None = None
        self.credibility = Credibility(settings.credibility)
        self.track_id = -1
        self.learn_calls = 0

    @property
    def active(self) -> bool:
        return self._tracker is not None

    @property
    def pl(self) -> int:
        return self.credibility.pl

    def start(self, image: np.ndarray, box: BoxXYWH, depth: np.ndarray | None = None,
              depth_scale: float = 0.001) -> FrameVerdict:
        """(Re-)initialise on ``box`` in ``image``: PL back to 0, a new warm-up, a new track id.

        A fresh tracker is built so nothing of a drifted model survives a re-identification.
        Raises whatever the tracker raises for an unusable box or image (nothing is changed then).
        Returns the verdict on the init frame itself: the given box, learned (the model is built
        from it), no PSR yet (0).
        """
        tracker = self._make_tracker()
        tracker.initialize(image, box)
        previous_pl = self.credibility.pl if self._tracker is not None else 0
        self._tracker = tracker
        self.credibility.reset()
        self.track_id += 1
        box = _floats(box)
        depth_m = self._depth(box, depth, depth_scale)
        assessment = Assessment(psr=0.0, psr_aver=0.0, pl=0, low=False, high=False,
                                depth_suspect=depth_m is None or depth_m < 0, depth_jumped=False,
                                previous_pl=previous_pl, reason=f"re-initialised on a new box (track {self.track_id})")
        return FrameVerdict(track_id=self.track_id, box=box,
                            depth_m=INVALID_DEPTH if depth_m is None else depth_m,
                            assessment=assessment, learned=True)

    def _depth(self, box: BoxXYWH, depth: np.ndarray | None, depth_scale: float) -> float | None:
        if depth is None:
            return None
        return target_depth(depth, box, depth_scale, self.settings.credibility.depth)

    def _sighting(self, image: np.ndarray, box: BoxXYWH, depth: np.ndarray | None, depth_scale: float,
                  depth_m: float | None, focal: tuple[float, float] | None) -> Sighting:
        """Bearing and depth of the box, and the share of it something nearer covers."""
        width = image.shape[1]
        fx, cx = focal if focal is not None else (width / (2.0 * DEFAULT_TAN_HALF_FOV), (width - 1) / 2.0)
        x, _, w, _ = box
        rules = self.settings.credibility.consistency
        target = -1.0 if depth_m is None else depth_m
        if depth is None:
            return Sighting(bearing_of(x + w / 2.0, cx, fx), target)
        front = foreground_share(depth, box, depth_scale, target, rules.foreground_gap_m)
        centre = central_foreground_share(depth, box, depth_scale, target, rules.centre_gap_m,
                                          self.settings.credibility.depth.central_fraction)
        return Sighting(bearing_of(x + w / 2.0, cx, fx), target, front, centre)

    def stop(self) -> None:
        self._tracker = None

    def step(self, image: np.ndarray, stamp_s: float, depth: np.ndarray | None = None,
             depth_scale: float = 0.001, focal: tuple[float, float] | None = None) -> FrameVerdict:
        """Track one frame: localise, judge credibility, learn if credible (or always if off).
        ``focal``: the camera's (fx, cx) for her bearing (default: a 58-degree field of view)."""
        if self._tracker is None:
            raise NotInitialised("no target: call start() with a box first")
        # the size is only re-estimated while the target is credibly in view (see EcoTracker.track)
        result = self._tracker.track(image, estimate_scale=self.credibility.pl == 0)
        box = _floats(result.box)
        depth_m = self._depth(box, depth, depth_scale)
        assessment = self.credibility.update(psr(result.response), depth_m, stamp_s,
                                             self._sighting(image, box, depth, depth_scale, depth_m, focal))
        no_valid_depth = depth_m is not None and depth_m < 0.0  # the source has depth, the box has none
        credible = (assessment.pl == 0 and not assessment.depth_jumped and not assessment.suspicious
                    and (self.settings.learn_on_low_psr or not assessment.low)
                    and (self.settings.learn_on_invalid_depth or not no_valid_depth))
        learn = credible or not self.settings.high_confidence_update
        if learn:
            self._tracker.learn()
            self.learn_calls += 1
        return FrameVerdict(
            track_id=self.track_id, box=box,
            depth_m=INVALID_DEPTH if depth_m is None else depth_m,
            assessment=assessment, learned=learn,
        )
