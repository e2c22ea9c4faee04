"""Run one tracker over one target, timing init and every frame (decoding excluded)."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from services.tracker.eco import EcoSettings, EcoTracker

from .otb import Target

logger = logging.getLogger(__name__)


@dataclass
class RunResult:
    """Boxes (N, 4), init time and per-frame times (frames 2..N) of one run.

    Wall-clock times (``perf_counter``) and CPU times of the process (``process_time``, all
    threads) are both kept: on a shared machine the CPU time is the steadier measure.
    """

    tracker: str
    target: str
    boxes: np.ndarray
    init_seconds: float
    frame_seconds: np.ndarray
    init_cpu_seconds: float
    frame_cpu_seconds: np.ndarray
    training_frames: np.ndarray  # bool per tracked frame: the filter was trained
    stage_seconds: dict[str, float] = field(default_factory=dict)

    @property
    def fps(self) -> float:
        """Frames per wall-clock second of init + track."""
        return (len(self.frame_seconds) + 1) / (self.init_seconds + float(self.frame_seconds.sum()))

    @property
    def cpu_fps(self) -> float:
        """Frames per CPU second of init + track."""
        return (len(self.frame_cpu_seconds) + 1) / (self.init_cpu_seconds + float(self.frame_cpu_seconds.sum()))


def run_eco(target: Target, settings: EcoSettings) -> RunResult:
    """ECO-HC with learning on every frame (the OTB protocol)."""
    tracker = EcoTracker(settings)
    x, y, w, h = (float(v) for v in target.truth[0])
    first = (x, y, w, h)
    start, cpu = time.perf_counter(), time.process_time()
    tracker.initialize(target.frames_rgb[0], first)
    init_seconds, init_cpu = time.perf_counter() - start, time.process_time() - cpu
    boxes = [first]
    times, cpu_times, trained = [], [], []
    for frame in target.frames_rgb[1:]:
        start, cpu = time.perf_counter(), time.process_time()
        result = tracker.track(frame)
        did_train = tracker.learn()
        times.append(time.perf_counter() - start)
        cpu_times.append(time.process_time() - cpu)
        trained.append(did_train)
        boxes.append(result.box)
    return RunResult("ECO-HC (ours)", target.name, np.array(boxes), init_seconds, np.array(times), init_cpu,
                     np.array(cpu_times), np.array(trained, dtype=bool), dict(tracker.stage_seconds))


def opencv_available(kind: str) -> bool:
    """Whether cv2 has the contrib tracker ``kind`` ("CSRT" or "KCF")."""
    return hasattr(cv2, f"Tracker{kind}")


def run_opencv(target: Target, kind: str) -> RunResult:
    """OpenCV contrib tracker on BGR frames (converted before timing)."""
    frames_bgr = [cv2.cvtColor(f, cv2.COLOR_RGB2BGR) for f in target.frames_rgb]
    tracker = getattr(cv2, f"Tracker{kind}").create()
    first = target.truth[0]
    rect = tuple(round(v) for v in first)
    start, cpu = time.perf_counter(), time.process_time()
    tracker.init(frames_bgr[0], rect)
    init_seconds, init_cpu = time.perf_counter() - start, time.process_time() - cpu
    boxes = [tuple(float(v) for v in first)]
    times, cpu_times = [], []
    last = boxes[0]
    for frame in frames_bgr[1:]:
        start, cpu = time.perf_counter(), time.process_time()
        ok, box = tracker.update(frame)
        times.append(time.perf_counter() - start)
        cpu_times.append(time.process_time() - cpu)
        if ok:
            last = tuple(float(v) for v in box)
        boxes.append(last)
    return RunResult(f"OpenCV {kind}", target.name, np.array(boxes), init_seconds, np.array(times), init_cpu,
                     np.array(cpu_times), np.zeros(len(times), dtype=bool))
