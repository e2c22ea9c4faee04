"""What the live page shows, kept from bus messages (pure: no I/O, thread-safe).

The bus callbacks feed ``ViewerState``; the HTTP handlers read ``snapshot()`` (JSON-ready),
``routes()`` and ``jpeg()`` (the latest frame, encoded once per frame and only when asked).
A service is ``ok`` while its liveliness token is up and its last ``Health`` is younger than
``stale_after_s``; ``down`` when its token went (a stopped or killed process loses it at once)
or its health stopped coming; the page paints ``down`` red.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from shared.schemas import Health, RGBDFrame, RobotPose, TargetPose, TargetTrack, VelocityCommand


@dataclass
class _Service:
    alive: bool | None = None
    health: Health | None = None
    health_at: float = 0.0
    changed_at: float = field(default_factory=time.monotonic)


class ViewerState:
    def __init__(self, history_s: float = 20.0, stale_after_s: float = 1.6, jpeg_quality: int = 80,
                 max_route_points: int = 20_000, min_step_m: float = 0.05) -> None:
        self.history_s = history_s
        self.stale_after_s = stale_after_s
        self.jpeg_quality = jpeg_quality
        self.max_route_points = max_route_points
        self.min_step_m = min_step_m
        self._lock = threading.Lock()
        self._frame: RGBDFrame | None = None
        self._jpeg: tuple[int, bytes] | None = None
        self._track: TargetTrack | None = None
        self._command: tuple[VelocityCommand, float] | None = None
        self._indicators: deque[tuple[int, float, float, float, int]] = deque()
        self._routes: dict[str, list[tuple[float, float]]] = {"robot": [], "person": []}
        self._services: dict[str, _Service] = {}
        self.frames = 0
        self.tracks = 0

    # --- bus side -------------------------------------------------------------------------
    def on_frame(self, frame: RGBDFrame) -> None:
        with self._lock:
            self._frame = frame
            self.frames += 1

    def on_track(self, track: TargetTrack) -> None:
        with self._lock:
            self._track = track
            self.tracks += 1
            self._indicators.append((track.stamp_ns, track.psr, track.psr_aver, track.depth_m, track.pl))
            oldest = track.stamp_ns - int(self.history_s * 1e9)
            while self._indicators and (self._indicators[0][0] < oldest or self._indicators[0][0] > track.stamp_ns):
                self._indicators.popleft()

    def on_command(self, command: VelocityCommand) -> None:
        with self._lock:
            self._command = (command, time.monotonic())

    def on_robot_pose(self, pose: RobotPose) -> None:
        """The robot's route from SLAM (or the simulator's truth); from odometry only without them."""
        if pose.source != "odometry":
            if not getattr(self, "_map_poses", False):
                self._map_poses = True
                with self._lock:
                    self._routes["robot"].clear()  # odometry's frame is not the map's: start again
        elif getattr(self, "_map_poses", False):
            return
        self._add_route_point("robot", pose.x, pose.y)

    def on_target_pose(self, pose: TargetPose) -> None:
        if pose.pl == 0:
            self._add_route_point("person", pose.map_x, pose.map_y)

    def _add_route_point(self, name: str, x: float, y: float) -> None:
        if not (math.isfinite(x) and math.isfinite(y)):
            return
        with self._lock:
            route = self._routes[name]
            if route and math.hypot(x - route[-1][0], y - route[-1][1]) < self.min_step_m:
                return
            route.append((round(x, 3), round(y, 3)))
            if len(route) > self.max_route_points:
                del route[: len(route) - self.max_route_points]

    def on_health(self, health: Health) -> None:
        with self._lock:
            service = self._services.setdefault(health.service, _Service())
            service.health, service.health_at = health, time.monotonic()

    def on_alive(self, name: str, alive: bool) -> None:
        with self._lock:
            service = self._services.setdefault(name, _Service())
            service.alive, service.changed_at = alive, time.monotonic()

    # --- page side ------------------------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        now = time.monotonic()
        with self._lock:
            frame, track, command = self._frame, self._track, self._command
            indicators = list(self._indicators)
            services = [self._service_status(name, s, now) for name, s in sorted(self._services.items())]
        last_stamp = indicators[-1][0] if indicators else 0
        return {
            "frame": None if frame is None else {"seq": frame.seq, "stamp_ns": frame.stamp_ns,
                                                 "width": frame.intrinsics.width, "height": frame.intrinsics.height},
            "track": None if track is None else {
                "seq": track.seq, "frame_seq": track.frame_seq, "stamp_ns": track.stamp_ns, "pl": track.pl,
                "psr": _num(track.psr), "psr_aver": _num(track.psr_aver), "depth_m": _num(track.depth_m),
                "box": [track.box.x, track.box.y, track.box.w, track.box.h], "center": list(track.center),
                "learned": track.learned, "latency_ms": round(track.latency_ms, 1), "track_id": track.track_id},
            "indicators": [[round((s - last_stamp) / 1e9, 3), _num(psr), _num(aver), _num(depth), pl]
                           for s, psr, aver, depth, pl in indicators],
            "command": None if command is None else {
                "linear": round(command[0].linear, 3), "angular": round(command[0].angular, 3),
                "reason": command[0].reason, "age_s": round(now - command[1], 2)},
            "services": services,
            "counts": {"frames": self.frames, "tracks": self.tracks},
        }

    def _service_status(self, name: str, service: _Service, now: float) -> dict[str, Any]:
        age = now - service.health_at if service.health is not None else None
        if service.alive is False:
            status = "down"
        elif age is None:
            status = "starting" if service.alive else "unknown"
        else:
            status = "down" if age > self.stale_after_s else "ok"
        health = service.health
        return {"name": name, "status": status, "alive": service.alive,
                "health_age_s": None if age is None else round(age, 2),
                "state": health.state if health else None,
                "frames_in": health.frames_in if health else 0, "frames_out": health.frames_out if health else 0,
                "dropped": health.dropped if health else 0, "rejected": health.rejected if health else 0,
                "detail": health.detail if health else ""}

    def latest_frame(self) -> RGBDFrame | None:
        with self._lock:
            return self._frame

    def routes(self) -> dict[str, list[tuple[float, float]]]:
        with self._lock:
            return {name: list(points) for name, points in self._routes.items()}

    def jpeg(self) -> tuple[int, bytes] | None:
        """(frame seq, JPEG) of the latest frame; encoded at most once per frame."""
        with self._lock:
            frame, cached = self._frame, self._jpeg
        if frame is None:
            return None
        if cached is not None and cached[0] == frame.seq:
            return cached
        ok, data = cv2.imencode(".jpg", cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR),
                                [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
        if not ok:
            return None
        encoded = (frame.seq, np.asarray(data).tobytes())
        with self._lock:
            self._jpeg = encoded
        return encoded


def _num(value: float) -> float | None:
    return round(value, 4) if math.isfinite(value) else None
