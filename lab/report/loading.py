"""Loading the streams the report needs from a recorder MCAP file (tolerant of torn files).

Frames are not decoded on the first pass (they are the bulk of a recording): only their capture
stamp (the MCAP publish time) and receive time are kept; :func:`load_frames` decodes the few
frames the contact sheet shows. A file the report cannot use (empty, not MCAP, foreign, or
without a single recorded bus message) raises ``UnusableRecording`` with the reason.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from lab.report.metrics import Received
from shared.codec import DecodeError
from shared.recording.mcapfile import RecordingReader
from shared.schemas import (
    BaseContact,
    GroundTruth,
    Message,
    RGBDFrame,
    RobotPose,
    TargetPose,
    TargetTrack,
    VelocityCommand,
)

log = logging.getLogger("humanfollow.report")


@dataclass
class Streams:
    """Everything of one run the report uses, in receive order."""

    truth: list[Received[GroundTruth]] = field(default_factory=list)
    tracks: list[Received[TargetTrack]] = field(default_factory=list)
    commands: list[Received[VelocityCommand]] = field(default_factory=list)
    robot_poses: list[Received[RobotPose]] = field(default_factory=list)
    target_poses: list[Received[TargetPose]] = field(default_factory=list)
    contacts: list[Received[BaseContact]] = field(default_factory=list)
    frame_receipts: list[tuple[int, int]] = field(default_factory=list)
    """(capture stamp, receive time) of every frame, ns"""
    undecodable: int = 0
    damage: list[str] = field(default_factory=list)


class UnusableRecording(ValueError):
    """The file holds nothing the report can use; the message says why."""


def check_usable(path: Path) -> None:
    """Raise ``UnusableRecording`` for a missing, empty or non-MCAP file."""
    if not path.is_file():
        raise UnusableRecording(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise UnusableRecording(f"{path}: the file is empty")
    with open(path, "rb") as stream:
        if stream.read(8) != b"\x89MCAP0\r\n":
            raise UnusableRecording(f"{path}: not an MCAP file (it does not start with the MCAP magic)")


_TYPES: dict[str, tuple[str, type[Message]]] = {
    "ground_truth": ("truth", GroundTruth), "target_track": ("tracks", TargetTrack),
    "velocity_command": ("commands", VelocityCommand), "robot_pose": ("robot_poses", RobotPose),
    "target_pose": ("target_poses", TargetPose), "base_contact": ("contacts", BaseContact)}


def load_streams(path: Path, robot_pose_keys: Iterable[str] = ()) -> Streams:
    """Read ``path``; robot poses only from ``robot_pose_keys`` (e.g. odometry; empty = all)."""
    check_usable(path)
    keys = set(robot_pose_keys)
    streams = Streams()
    reader = RecordingReader(path)
    seen = 0
    for item in reader:
        seen += 1
        if item.schema_name == "rgbd_frame":
            streams.frame_receipts.append((item.publish_time_ns, item.log_time_ns))
            continue
        entry = _TYPES.get(item.schema_name)
        if entry is None or (item.schema_name == "robot_pose" and keys and item.key not in keys):
            continue
        name, schema = entry
        try:
            message = item.decode(schema)
        except DecodeError as error:
            streams.undecodable += 1
            log.error("report: undecodable %s on %s: %s", item.schema_name, item.key, error)
            continue
        getattr(streams, name).append(Received(item.log_time_ns, message))
    streams.damage = [str(d) for d in reader.damage if "without footer" not in d.reason]
    if not seen:
        why = (f"only foreign channels ({', '.join(sorted(reader.foreign)[:3])})" if reader.foreign
               else "no recorded bus messages")
        raise UnusableRecording(f"{path}: {why}; the report needs a recording made by the recorder")
    return streams


def load_frames(path: Path, stamps: set[int]) -> dict[int, RGBDFrame]:
    """Decode the frames whose capture stamp is in ``stamps``."""
    frames: dict[int, RGBDFrame] = {}
    for item in RecordingReader(path):
        if item.schema_name == "rgbd_frame" and item.publish_time_ns in stamps and item.publish_time_ns not in frames:
            try:
                frames[item.publish_time_ns] = item.decode(RGBDFrame)
            except DecodeError as error:
                log.error("report: undecodable frame at %d: %s", item.publish_time_ns, error)
    return frames
