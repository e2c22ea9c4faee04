"""Open-loop renders of a scenario: as bus messages, or written into an MCAP recording.

The recording has the layout of ``services.recorder`` (Foxglove's schemas by default, or with
``codec="raw"`` the ``shared.codec.encode`` bytes), with the sim stamp as log time, and chunks
cut by size only, so the same scenario and seed give the same file bytes.
Replay it with ``python -m services.replay`` like any recording.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Literal

from services.sim.scenarios import Scenario, get_scenario
from services.sim.simulation import SimSettings, Simulation
from shared.codec import encode
from shared.keys import Keys, Topic
from shared.recording.mcapfile import RecordingWriter, WriterSettings
from shared.schemas import GroundTruth, RGBDFrame, RobotPose

NEVER_S = 1e9
"""Flush interval that never triggers: chunks are cut by size, independent of wall time."""


def render_messages(scenario_name: str | Scenario, seed: int, settings: SimSettings, keys: Keys,
                    duration_s: float | None = None) -> Iterator[tuple[Topic, RGBDFrame | GroundTruth | RobotPose]]:
    """(topic, message) for every frame of an open-loop run: frame, truth, odometry, SLAM pose."""
    scenario = get_scenario(scenario_name) if isinstance(scenario_name, str) else scenario_name
    sim = Simulation(scenario, seed, settings, closed_loop=False)
    frames = sim.frame_count if duration_s is None else int(round(duration_s * settings.fps))
    for step in sim.run(frames):
        yield keys.frames, step.frame
        yield keys.ground_truth, step.truth
        yield keys.odometry, step.odometry
        yield keys.slam_pose, step.slam


def render_to_mcap(scenario_name: str | Scenario, seed: int, out: Path, settings: SimSettings, keys: Keys,
                   duration_s: float | None = None, compress: bool = False,
                   codec: Literal["foxglove", "raw"] = "foxglove") -> int:
    """Write the open-loop render into ``out``; returns the number of messages written.

    ``compress`` (zstd depth inside the payload) applies to the raw codec only."""
    writer = RecordingWriter(WriterSettings(path=Path(out), flush_interval_s=NEVER_S, codec=codec))
    try:
        for topic, message in render_messages(scenario_name, seed, settings, keys, duration_s):
            if codec == "raw":
                writer.write(topic.key, encode(message, compress=compress), message.type,
                             message.stamp_ns, message.stamp_ns)
            else:
                writer.write_message(topic.key, message, message.stamp_ns)
    finally:
        writer.close()
    return writer.messages_written
