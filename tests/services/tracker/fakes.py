"""A scripted stand-in for the ECO-HC core: PSR and box per frame chosen by the test.

The response map is two-level (k points at 1, the rest 0), whose PSR is exactly
sqrt((N - k) / k): so a test can ask for a PSR and get it to within rounding.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

N_POINTS = 40_000


def response_with_psr(target: float) -> np.ndarray:
    k = max(1, round(N_POINTS / (1.0 + target * target)))
    response = np.zeros(N_POINTS, dtype=np.float32)
    response[:k] = 1.0
    return response.reshape(200, 200)


def exact_psr(target: float) -> float:
    k = max(1, round(N_POINTS / (1.0 + target * target)))
    return math.sqrt((N_POINTS - k) / k)


@dataclass(frozen=True)
class FakeResult:
    box: tuple[float, float, float, float]
    response: np.ndarray
    peak_value: float = 1.0


@dataclass
class ScriptedTracker:
    """Plays back ``psrs`` (the last value repeats); logs every call."""

    psrs: Sequence[float]
    box: tuple[float, float, float, float] = (40.0, 30.0, 20.0, 40.0)
    fail_on_frame: int | None = None
    calls: list[str] = field(default_factory=list)
    init_images: list[np.ndarray] = field(default_factory=list)
    scale_estimated: list[bool] = field(default_factory=list)
    tracked: int = 0

    def initialize(self, image: np.ndarray, box: tuple[float, float, float, float]) -> None:
        if image.ndim not in (2, 3) or image.shape[0] < 8 or image.shape[1] < 8:
            raise ValueError(f"image of shape {image.shape} is too small to track in")
        if box[0] >= image.shape[1] or box[1] >= image.shape[0]:
            raise ValueError(f"box {box} lies outside the image")
        self.calls.append("initialize")
        self.init_images.append(image)
        self.box = tuple(float(v) for v in box)  # type: ignore[assignment]

    def track(self, image: np.ndarray, estimate_scale: bool = True) -> FakeResult:
        self.scale_estimated.append(estimate_scale)
        if self.fail_on_frame is not None and self.tracked == self.fail_on_frame:
            self.tracked += 1
            raise FloatingPointError("scripted failure")
        value = self.psrs[min(self.tracked, len(self.psrs) - 1)]
        self.tracked += 1
        self.calls.append("track")
        return FakeResult(box=self.box, response=response_with_psr(value))

    def learn(self) -> None:
        self.calls.append("learn")


class TrackerFactory:
    """Builds ScriptedTrackers that all play the same script; keeps them for inspection."""

    def __init__(self, psrs: Sequence[float], fail_on_frame: int | None = None) -> None:
        self.psrs = list(psrs)
        self.fail_on_frame = fail_on_frame
        self.made: list[ScriptedTracker] = []

    def __call__(self) -> ScriptedTracker:
        tracker = ScriptedTracker(self.psrs, fail_on_frame=self.fail_on_frame)
        self.made.append(tracker)
        return tracker

    @property
    def calls(self) -> list[str]:
        return [call for tracker in self.made for call in tracker.calls]
