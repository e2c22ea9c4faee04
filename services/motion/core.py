"""Motion core: TargetTrack -> position in ``base_link`` -> follow controller. No I/O.

A track is first *admitted* (:meth:`MotionCore.admit`): plausible (``shared.plausibility``:
finite, centre inside the image, depth within the sensor range) and fresh by its capture stamp
(``shared.freshness``, limit ``controller.stale_after_s``). The controller then times the track
from its estimated capture time, not from its arrival, so motion never acts on a track older
than its staleness limit, however late it was delivered.

Depth frames (:meth:`MotionCore.on_frame`, off the command path) become obstacle points without
the target's body (``services.motion.obstacles``); every command then passes the obstacle limiter
(``services.motion.safety``), which slows, stops or turns the base so that it never drives within
``safety.stop_distance_m`` of anything but her. Without depth frames nothing is limited.

Stopped at PL 2 (a zero command went out, the track is fresh), the base may (off by default) drive slowly to a
standoff from her last credible position (``services.motion.recovery``; reason ``recovering``,
through the obstacle limiter), then, after losing her at the side of the image, it turns in place
towards her predicted bearing (``services.motion.search``; reason ``searching``, linear exactly 0: a round
base turning in place sweeps nothing new, so the obstacle limiter has nothing to cut).
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from pydantic import BaseModel, ConfigDict, Field

from services.motion.controller import ControllerSettings, ControlOutput, FollowController, Observation
from services.motion.obstacles import ObstacleMemory, ObstacleSettings, Pose, TargetBody, obstacle_cloud
from services.motion.recovery import Recovery, RecoverySettings
from services.motion.safety import ObstacleLimiter, SafetySettings
from services.motion.search import Search, SearchSettings
from shared.freshness import CaptureClock, FreshnessSettings
from shared.geometry import CameraMount, PlanarPoint, kinect_intrinsics, target_in_base
from shared.plausibility import Implausible, TrackLimits, check_track
from shared.schemas import CameraIntrinsics, RGBDFrame, StopReason, TargetTrack

log = logging.getLogger("humanfollow.motion")


class MotionSettings(BaseModel):
    """Everything the motion core needs: camera model, mount, controller, command rate."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    intrinsics: CameraIntrinsics = Field(default_factory=kinect_intrinsics, description="colour camera pinhole model")
    mount: CameraMount = Field(default_factory=CameraMount, description="camera-to-base extrinsics")
    controller: ControllerSettings = Field(default_factory=ControllerSettings, description="gains, limits, safety",
                                           json_schema_extra={"cli": "flatten"})
    max_depth_m: float = Field(default=8.0, gt=0.0, description="depths beyond this are treated as invalid, m")
    behind_surface_m: float = Field(
        default=0.1, ge=0.0, le=0.5, description="body axis behind the seen surface (half the chest depth), m")
    rate_hz: float = Field(default=20.0, ge=5.0, le=200.0, description="minimum command rate (heartbeat), Hz")
    max_rate_hz: float = Field(
        default=50.0, ge=5.0, le=500.0,
        description="maximum command rate, Hz: tracks arriving faster wait (the newest counts), so a flood "
        "of tracks cannot flood the base")
    tracks: TrackLimits = Field(default_factory=TrackLimits, description="what a track must satisfy to be used")
    lockstep: bool = Field(
        default=False, description="the frame source waits for the tracker and for this service's answer (a "
        "simulator in lockstep): the controller runs on the frames' capture stamps, one command per track, "
        "and a heartbeat only repeats the last command until the track is stale in frame time, so the "
        "commands do not depend on the machine's speed (LockstepMotionLoop, docs/sim.md)")
    obstacles: ObstacleSettings = Field(default_factory=ObstacleSettings, description="depth image -> obstacles")
    safety: SafetySettings = Field(default_factory=SafetySettings, description="the obstacle limiter")
    search: SearchSettings = Field(default_factory=SearchSettings, description="the turn in place after a loss")
    recovery: RecoverySettings = Field(
        default_factory=RecoverySettings, description="the drive to where she was last seen, after a loss")


class MotionCore:
    """Feeds tracker results to the controller; the adapter calls :meth:`command` on a clock."""

    def __init__(self, settings: MotionSettings) -> None:
        self.settings = settings
        self.controller = FollowController(settings.controller)
        self.rejected_tracks = 0
        self.clock = CaptureClock(FreshnessSettings(max_age_s=settings.controller.stale_after_s))
        self.limiter = ObstacleLimiter(settings.safety)
        self.memory = ObstacleMemory(settings.obstacles, settings.intrinsics, settings.mount)
        self._body: TargetBody | None = None      # written by on_track, read by on_frame (another thread)
        self._pose = Pose()                       # dead-reckoned from the commands sent (obstacle memory)
        self._frame_s = 0.0                       # the newest depth frame's capture stamp, s
        self._sent = (0.0, 0.0)
        self._last_command_s: float | None = None
        self._target: PlanarPoint | None = None
        self.action = "clear"
        self.limited_commands = 0
        self.search = Search(settings.search)
        self.recovery = Recovery(settings.recovery)
        self._pl = 0                              # the newest track's PL

    def admit(self, track: TargetTrack, arrived_s: float) -> tuple[Implausible | None, float]:
        """Whether the track may be used, and its age by capture stamp when it arrived (>= 0)."""
        size = (self.settings.intrinsics.width, self.settings.intrinsics.height)
        problem = check_track(track, size, self.settings.tracks)
        if problem is not None:
            return problem, 0.0
        judged = self.clock.judge(track.stamp_ns, arrived_s)
        if not judged.accepted:
            return Implausible(f"track-{judged.verdict}",
                               f"track {track.seq} (frame {track.frame_seq}) is {judged.age_s:.3f} s old by its "
                               f"capture stamp (limit {self.settings.controller.stale_after_s:g} s)"), judged.age_s
        return None, max(0.0, judged.age_s)

    def position_of(self, track: TargetTrack) -> PlanarPoint | None:
        """The tracked person's floor position in ``base_link`` (None without a valid depth)."""
        u, v = track.center
        s = self.settings
        return target_in_base(u, v, track.depth_m, s.intrinsics, s.mount, s.max_depth_m, s.behind_surface_m)

    def on_track(self, track: TargetTrack, received_s: float) -> PlanarPoint | None:
        """Take one tracker result captured at host monotonic time ``received_s`` (arrival minus its age)."""
        position = self.position_of(track)
        if position is None and track.pl == 0:
            self.rejected_tracks += 1
        if track.depth_m > 0:   # without a depth (she squats, she is too close) her last body stays excluded
            self._body = TargetBody(track.box, track.depth_m, position)
        self._target = position if track.pl == 0 else None
        self._pl = track.pl
        self.controller.observe(Observation(track.stamp_ns, received_s, track.pl, track.track_id, position))
        if track.pl == 0 and position is not None:
            self.search.seen(position, *self.controller.person_motion, received_s, self._pose, track.depth_m)
            self.recovery.seen(position, *self.controller.person_motion, self._pose)
        elif track.pl != 0:
            self.search.lost(track.depth_m, received_s)
        return position

    def on_frame(self, frame: RGBDFrame) -> None:
        """Obstacles of a depth frame, without her body as the newest track shows it.

        The memory is timed by the frames' capture stamps, not by host time: in lockstep the
        simulator pauses while the tracker works, and host time once made "stood still for 0.8 s"
        and "seen within 5 s" depend on the machine's load (a person walking past became a static
        obstacle on a slow machine, and remembered points never expired: they were aged against
        the sim-time command clock)."""
        if frame.depth is None or not self.settings.safety.enabled:
            return
        cloud = obstacle_cloud(frame.depth, frame.stamp_ns, frame.intrinsics, self.settings.mount,
                               self.settings.obstacles, self._body)
        self._frame_s = max(self._frame_s, frame.stamp_ns / 1e9)
        self.memory.add(cloud, self._pose, self._frame_s, self._target)

    def command(self, now_s: float) -> ControlOutput:
        out = self.controller.step(now_s)
        dt = 0.0 if self._last_command_s is None else min(max(now_s - self._last_command_s, 0.0), 0.2)
        self._last_command_s = now_s
        self._pose = self._pose.moved(*self._sent, dt)
        out = self._recovered(out, now_s, dt)
        if out.reason != "recovering":
            out = self._searched(out, now_s, dt)
        if self.memory.newest_stamp_ns is not None and out.linear > 0.0:
            towards = self.recovery.goal_in_base(self._pose) if out.reason == "recovering" else self._target
            limited = self.limiter.limit(out.linear, out.angular, self.memory.points(self._pose, self._frame_s),
                                         towards)
            if limited.action != self.action:
                log.info("motion: obstacle limiter %s (free %.2f m)", limited.action, limited.free_m)
                self.action = limited.action
            if limited.linear != out.linear or limited.angular != out.angular:
                self.limited_commands += 1
                self.controller.hold(limited.linear, limited.angular)
                if out.reason == "recovering":   # only the drive's own speeds: a stale hold once started it at 0.92 m/s
                    self.recovery.held(limited.linear, limited.angular)
                reason: StopReason = "recovering" if out.reason == "recovering" else "limit"
                out = ControlOutput(limited.linear, limited.angular, reason, out.source_stamp_ns)
        self._sent = (out.linear, out.angular)
        return out

    def _recovered(self, out: ControlOutput, now_s: float, dt: float) -> ControlOutput:
        """The drive to where she was last seen instead of the stop, when the base stopped at PL 2 (a
        zero command went out: the stop always comes first) or already drives; a stale track (a dead
        tracker, a fault) ends it for this loss."""
        if out.reason == "stopped-stale":
            if self.recovery.active:
                log.info("motion: recovery drive cancelled (no fresh track)")
            self.recovery.cancel()
            return out
        active = self.recovery.active
        if out.reason != "stopped-lost" or self._pl != 2 or not (active or self._sent == (0.0, 0.0)):
            return out
        refusals = self.recovery.refusals
        drive = self.recovery.drive(now_s, self._pose, dt, self._clear_m())
        if drive is None:
            if active:
                log.info("motion: recovery drive over")
            elif self.recovery.refusals > refusals:
                log.info("motion: no recovery drive (%s)", self.recovery.refused)
            return out
        if not active:
            goal = self.recovery.goal
            assert goal is not None
            log.info("motion: recovering: driving to where she was last seen (%.2f, %.2f) m from (%.2f, %.2f) m",
                     goal.x, goal.y, self._pose.x, self._pose.y)
        self.controller.hold(*drive)
        return ControlOutput(drive[0], drive[1], "recovering", out.source_stamp_ns)

    def _clear_m(self) -> Callable[[float], float] | None:
        """How far a straight drive towards a heading is free (None: no obstacle view)."""
        if not self.settings.safety.enabled or self.memory.newest_stamp_ns is None:
            return None
        points = self.memory.points(self._pose, self._frame_s)
        return lambda heading: self.limiter.straight_free(points, heading)

    def _searched(self, out: ControlOutput, now_s: float, dt: float) -> ControlOutput:
        """The search turn instead of the stop, when the base stopped at PL 2 (a zero command went
        out: the stop always comes first) or already searches; never on a stale track."""
        if out.reason != "stopped-lost" or self._pl != 2 or not (self.search.active or self._sent == (0.0, 0.0)):
            return out
        was_active = self.search.active
        turn = self.search.turn(now_s, self._pose, dt)
        if turn is None:
            if was_active:
                log.info("motion: search over (predicted bearing %.2f rad)",
                         self.search.predicted_bearing(now_s, self._pose) or 0.0)
            return out
        if not was_active:
            log.info("motion: searching: turning towards her predicted bearing %.2f rad",
                     self.search.predicted_bearing(now_s, self._pose) or 0.0)
        self.controller.hold(0.0, turn)
        return ControlOutput(0.0, turn, "searching", out.source_stamp_ns)
