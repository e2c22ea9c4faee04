"""Motion core: TargetTrack -> position in ``base_link`` -> follow controller. No I/O."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from services.motion.controller import ControllerSettings, ControlOutput, FollowController, Observation
from shared.geometry import CameraMount, PlanarPoint, kinect_intrinsics, target_in_base
from shared.schemas import CameraIntrinsics, TargetTrack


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


class MotionCore:
    """Feeds tracker results to the controller; the adapter calls :meth:`command` on a clock."""

    def __init__(self, settings: MotionSettings) -> None:
        self.settings = settings
        self.controller = FollowController(settings.controller)
        self.rejected_tracks = 0

    def position_of(self, track: TargetTrack) -> PlanarPoint | None:
        """The tracked person's floor position in ``base_link`` (None without a valid depth)."""
        u, v = track.center
        s = self.settings
        return target_in_base(u, v, track.depth_m, s.intrinsics, s.mount, s.max_depth_m, s.behind_surface_m)

    def on_track(self, track: TargetTrack, received_s: float) -> PlanarPoint | None:
        """Take one tracker result received at host monotonic time ``received_s``."""
        position = self.position_of(track)
        if position is None and track.pl == 0:
            self.rejected_tracks += 1
        self.controller.observe(Observation(track.stamp_ns, received_s, track.pl, track.track_id, position))
        return position

    def command(self, now_s: float) -> ControlOutput:
        return self.controller.step(now_s)
