"""Every message that crosses the bus.

Each model is frozen, rejects unknown fields, carries a ``type`` literal (the discriminator of
``AnyMessage``), the ``schema_version`` it was written with, ``stamp_ns`` (capture time of the
data it describes, in nanoseconds: wall clock for real sensors, sim time for the simulator) and a
per-publisher ``seq``. Images are numpy arrays (see ``shared.arrays``); geometry is in pixels
(image), metres and radians (robot and map frames, REP-103: x forward, y left, yaw CCW).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from shared.arrays import DepthImage, Embeddings, RGBImage
from shared.boxes import iou_xywh

SCHEMA_VERSION = 1
"""Bumped on any incompatible change; receivers reject other versions (see ``shared.codec``)."""

PersonLost = Literal[0, 1, 2]
"""PL: 0 = tracking is credible, 1 = not credible (stop, don't learn), 2 = lost for long (re-id)."""


class Frozen(BaseModel):
    """Base for value objects: immutable, strict about unknown fields, numpy arrays allowed."""

    model_config = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True)


class Message(Frozen):
    """Fields common to every bus message."""

    schema_version: int = SCHEMA_VERSION
    stamp_ns: int = Field(ge=0, description="capture time of the described data, ns")
    seq: int = Field(ge=0, description="per-publisher sequence number")

    @field_validator("schema_version")
    @classmethod
    def _known_version(cls, version: int) -> int:
        if version != SCHEMA_VERSION:
            raise ValueError(f"schema_version {version} is not supported (expected {SCHEMA_VERSION})")
        return version


def _finite(value: float, name: str) -> float:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


class Box(Frozen):
    """Axis-aligned image box: top-left corner (0-based pixels) and size."""

    x: float
    y: float
    w: float = Field(gt=0)
    h: float = Field(gt=0)

    @model_validator(mode="after")
    def _all_finite(self) -> Box:
        for name in ("x", "y", "w", "h"):
            _finite(getattr(self, name), name)
        return self

    @property
    def center(self) -> tuple[float, float]:
        return (self.x + self.w / 2.0, self.y + self.h / 2.0)

    def iou(self, other: Box) -> float:
        return iou_xywh((self.x, self.y, self.w, self.h), (other.x, other.y, other.w, other.h))


class CameraIntrinsics(Frozen):
    """Pinhole intrinsics of the colour image; depth is registered to colour."""

    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    depth_scale: float = Field(default=0.001, gt=0, description="metres per depth unit")


class RGBDFrame(Message):
    """One camera frame. ``depth`` is None for RGB-only sources (OTB, webcams)."""

    type: Literal["rgbd_frame"] = "rgbd_frame"
    frame_id: str = "camera"
    intrinsics: CameraIntrinsics
    rgb: RGBImage
    depth: DepthImage | None = None

    @model_validator(mode="after")
    def _shapes_match_intrinsics(self) -> RGBDFrame:
        size = (self.intrinsics.height, self.intrinsics.width)
        if self.rgb.shape[:2] != size:
            raise ValueError(f"rgb shape {self.rgb.shape} does not match intrinsics {size}")
        if self.depth is not None and self.depth.shape != size:
            raise ValueError(f"depth shape {self.depth.shape} does not match intrinsics {size}")
        return self


InitSource = Literal["operator", "reid", "groundtruth"]


class TargetInit(Message):
    """Start (or restart) tracking from ``box`` in the frame numbered ``frame_seq``."""

    type: Literal["target_init"] = "target_init"
    frame_id: str = "camera"
    frame_seq: int = Field(ge=0)
    box: Box
    source: InitSource


class TargetTrack(Message):
    """The tracker's result for one frame (``stamp_ns`` and ``frame_seq`` are the frame's)."""

    type: Literal["target_track"] = "target_track"
    frame_id: str = "camera"
    frame_seq: int = Field(ge=0)
    track_id: int = Field(ge=0, description="incremented at every (re-)initialisation")
    box: Box
    center: tuple[float, float]
    depth_m: float = Field(description="robust target depth in metres; -1 when invalid/absent")
    psr: float
    psr_aver: float
    pl: PersonLost
    learned: bool = Field(description="the model and sample space were updated on this frame")
    latency_ms: float = Field(ge=0, description="frame received -> result published")


class FaceGallery(Message):
    """The enrolled person's face embeddings (L2-normalised SFace vectors)."""

    type: Literal["face_gallery"] = "face_gallery"
    person_id: str
    embeddings: Embeddings


class Reacquired(Message):
    """Re-identification found the enrolled person: re-initialise the tracker on ``box``."""

    type: Literal["reacquired"] = "reacquired"
    frame_id: str = "camera"
    frame_seq: int = Field(ge=0)
    box: Box = Field(description="segmented upper body, the tracker's new target")
    face_box: Box = Field(description="the matched face; for a body match, the head of the body segment")
    similarity: float = Field(ge=-1.0, le=1.0, description="face: cosine similarity; body: the body score")
    depth_m: float
    cue: Literal["face", "body"] = Field(default="face", description="what recognised her")
    body_score: float | None = Field(default=None, description="body match: its score against the body gallery")
    body_next_best: float | None = Field(default=None, description="body match: the next-best candidate's score")
    body_risk: float | None = Field(default=None, description="body match: the look-alike risk it had to beat")
    body_margin: float | None = Field(default=None, description="body match: score - max(next best, risk)")
    body_descriptor: float | None = Field(default=None, description="body match with a learned embedding: the "
                                                                     "weight-free descriptor's score before fusion")
    body_embedding: float | None = Field(default=None, description="body match with a learned embedding: its "
                                                                    "cosine with the gallery's embeddings")
    reason: str = Field(default="", description="why it was accepted")


class EnrolRequest(Message):
    """Ask re-id to (re-)enrol: the face inside ``box``, or the best face near the centre."""

    type: Literal["enrol_request"] = "enrol_request"
    box: Box | None = None


class Ack(Message):
    """Reply to a request made through a queryable."""

    type: Literal["ack"] = "ack"
    ok: bool
    detail: str = ""


class FrameDone(Message):
    """A lockstep participant is done with frame ``frame_seq`` (``stamp_ns`` is the frame's): what it
    sent for that frame (an init, a re-acquisition) went out before this. A source in lockstep waits
    for it before the next frame, so what the service did cannot depend on how fast it was."""

    type: Literal["frame_done"] = "frame_done"
    frame_seq: int = Field(ge=0)
    service: str = Field(description="who is done with the frame")
    sent_target: bool = Field(default=False, description="an init or a re-acquisition for the tracker went "
                                                         "out with this frame: the tracker starts on it next")


class IdentityCheck(Message):
    """Re-id's check, at PL = 0, that the tracked box is still the enrolled person
    (``services.reid.identity``): ``failed`` -> the tracker goes to PL 1 at once, ``mismatch`` -> PL 2
    and no learning; ``confirmed`` changes nothing. Only the named track is concerned."""

    type: Literal["identity_check"] = "identity_check"
    frame_id: str = "camera"
    frame_seq: int = Field(ge=0, description="the frame the faces were detected in")
    track_id: int = Field(ge=0, description="the track whose box was checked")
    verdict: Literal["confirmed", "failed", "mismatch"]
    cue: Literal["face"] = Field(default="face", description="what was checked")
    similarity: float = Field(ge=-1.0, le=1.0, description="the face on the box against the gallery")
    detail: str = Field(default="", description="why, for the logs")


PoseSource = Literal["odometry", "slam", "truth"]


class RobotPose(Message):
    """The robot base pose in ``frame_id`` (``map`` for SLAM, ``odom`` for odometry)."""

    type: Literal["robot_pose"] = "robot_pose"
    frame_id: str = "map"
    x: float
    y: float
    yaw: float
    covariance: tuple[float, ...] = Field(
        default=(0.0,) * 9, description="row-major 3x3 covariance of (x, y, yaw)"
    )
    source: PoseSource

    @field_validator("covariance")
    @classmethod
    def _three_by_three(cls, cov: tuple[float, ...]) -> tuple[float, ...]:
        if len(cov) != 9:
            raise ValueError(f"covariance must have 9 entries, got {len(cov)}")
        return cov


class TargetPose(Message):
    """The person in the robot frame (``base_link``) and in the map frame."""

    type: Literal["target_pose"] = "target_pose"
    frame_id: str = "map"
    frame_seq: int = Field(ge=0)
    robot_x: float = Field(description="metres ahead of the robot")
    robot_y: float = Field(description="metres to the robot's left")
    map_x: float
    map_y: float
    pl: PersonLost


StopReason = Literal["following", "stopped-lost", "stopped-stale", "limit", "searching", "recovering"]
"""Why the command is what it is. ``searching``: stopped at PL 2, turning in place (linear 0)
towards where she left the image (services/motion/search.py); ``recovering``: stopped at PL 2,
driving slowly to a standoff from her last credible position (services/motion/recovery.py);
neither is a stop nor following a box."""


class VelocityCommand(Message):
    """Base velocity; published at a fixed rate, zeros included, so silence means failure."""

    type: Literal["velocity_command"] = "velocity_command"
    frame_id: str = "base_link"
    linear: float = Field(description="m/s, forward positive")
    angular: float = Field(description="rad/s, counter-clockwise positive")
    reason: StopReason

    @model_validator(mode="after")
    def _finite_speeds(self) -> VelocityCommand:
        _finite(self.linear, "linear")
        _finite(self.angular, "angular")
        return self


class Health(Message):
    """A service's periodic self-report, published by a thread of its own.

    ``progress`` and ``inputs`` are what a watchdog needs: the health thread keeps publishing
    while the service's loop is stuck, so a fresh ``Health`` alone proves only that the process
    runs. A loop that stops advancing ``progress`` while ``inputs`` keep arriving is hung.
    Both default to 0 so that a ``Health`` written before they existed still decodes.
    """

    type: Literal["health"] = "health"
    service: str
    state: Literal["starting", "running", "degraded", "stopping"]
    frames_in: int = Field(ge=0)
    frames_out: int = Field(ge=0)
    dropped: int = Field(ge=0)
    rejected: int = Field(ge=0)
    detail: str = ""
    progress: int = Field(default=0, ge=0, description="work done by the service's loop (it alone advances it)")
    inputs: int = Field(default=0, ge=0, description="messages its subscriptions received (counted by the bus)")
    allowance_s: float = Field(
        default=0.0, ge=0.0, description="the loop is in a long step that may show no progress this long, s")


class PersonState(Frozen):
    """One simulated person in the world (map frame)."""

    person_id: str
    x: float
    y: float
    yaw: float
    is_target: bool


PERSON_CELL_CHARS = "0123456789abcdefghijklmnopqrstuvwxyz"
"""Cell characters of :class:`VisibleIds`: person ``k`` of ``GroundTruth.people`` is ``PERSON_CELL_CHARS[k]``."""
NO_PERSON_CELL = "."


class VisibleIds(Frozen):
    """Who is visible where: the renderer's per-pixel person ids, sampled every ``step_px`` pixels.

    ``cells`` holds ``rows * columns`` characters, row-major, one per cell (the pixel at the cell's
    centre): ``.`` where no person is visible (scenery), else the person's index in
    ``GroundTruth.people`` as a :data:`PERSON_CELL_CHARS` character. A string, so the recording's
    JSON carries it as it is.
    """

    step_px: int = Field(gt=0)
    columns: int = Field(gt=0)
    rows: int = Field(gt=0)
    cells: str

    @model_validator(mode="after")
    def _size_matches(self) -> VisibleIds:
        if len(self.cells) != self.rows * self.columns:
            raise ValueError(f"cells has {len(self.cells)} characters, expected {self.rows} x {self.columns}")
        return self

    def person_at(self, u: float, v: float) -> int | None:
        """Index of the person visible at image point (u, v) (None: scenery or outside the image)."""
        col, row = int(u // self.step_px), int(v // self.step_px)
        if not (0 <= col < self.columns and 0 <= row < self.rows):
            return None
        char = self.cells[row * self.columns + col]
        return None if char == NO_PERSON_CELL else PERSON_CELL_CHARS.find(char)


class GroundTruth(Message):
    """What really happened in frame ``frame_seq`` (from a dataset or the simulator)."""

    type: Literal["ground_truth"] = "ground_truth"
    frame_id: str = "camera"
    frame_seq: int = Field(ge=0)
    target_box: Box | None = Field(description="None when the target is absent from the image")
    visible_fraction: float = Field(ge=0.0, le=1.0, description="share of the target not occluded")
    target_distance_m: float | None = None
    people: tuple[PersonState, ...] = ()
    robot: RobotPose | None = None
    visible_ids: VisibleIds | None = Field(default=None, description="who is visible where (simulator only)")


class BaseContact(Message):
    """The simulated base's bumper, per frame: how often and how long it touched anything so far,
    what it touches now and its clearances (edge to edge, ``None`` when nothing is of that kind)."""

    type: Literal["base_contact"] = "base_contact"
    frame_id: str = "map"
    bumps: int = Field(ge=0, description="steps refused by the bumper since the start (a collision each)")
    contact_s: float = Field(ge=0, description="sim seconds in contact with anything since the start")
    touching: tuple[str, ...] = Field(default=(), description="what the base touches now: wall, box, pillar, "
                                                               "person:<id>")
    clearance_m: float | None = Field(
        default=None, description="robot edge to the nearest obstacle or non-target person, m")
    target_clearance_m: float | None = Field(default=None, description="robot edge to the target's body, m")


AnyMessage = Annotated[
    RGBDFrame | TargetInit | TargetTrack | FaceGallery | Reacquired | EnrolRequest | Ack | RobotPose | TargetPose
    | VelocityCommand | Health | GroundTruth | BaseContact | FrameDone | IdentityCheck,
    Field(discriminator="type"),
]


def message_type(message: Message) -> str:
    """The ``type`` literal of a concrete message (``Message`` itself declares none: each subclass's
    ``type`` is a one-value Literal, so its default is its value)."""
    return str(type(message).model_fields["type"].default)
