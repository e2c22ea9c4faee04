"""A demo-style recording in the Foxglove layout: Foxglove's schemas, mcap's decoders, the tracks again."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest
from foxglove import messages as foxglove_messages
from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory

from shared.codec import MESSAGE_TYPES
from shared.recording.mcapfile import RecordingReader, WriterSettings
from shared.schemas import TargetTrack

from .demo_run import make_demo_recordings, replay_through_tracker

SECONDS = 3.0


class JsonDecoderFactory(McapDecoderFactory):
    def decoder_for(self, message_encoding, schema):  # type: ignore[no-untyped-def]
        return json.loads if message_encoding == "json" else None


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("demo")
    paths = {"jpeg": folder / "demo.mcap", "rgb8": folder / "demo-rgb8.mcap"}
    make_demo_recordings(folder, SECONDS, [WriterSettings(path=paths["jpeg"]),
                                           WriterSettings(path=paths["rgb8"], color="rgb8")])
    return paths


def test_every_channel_is_in_a_foxglove_schema_and_every_message_decodes(recordings) -> None:
    with open(recordings["jpeg"], "rb") as stream:
        reader = make_reader(stream, decoder_factories=[ProtobufDecoderFactory(), JsonDecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        validators = {}
        seen: dict[str, str] = {}
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            seen[channel.topic] = schema.name
            if channel.message_encoding == "protobuf":
                assert schema.encoding == "protobuf" and schema.name.startswith("foxglove."), channel.topic
                sdk = getattr(foxglove_messages, schema.name.removeprefix("foxglove.")).get_schema()
                assert (schema.name, schema.data) == (sdk.name, sdk.data), channel.topic  # the SDK's own schema
            else:
                assert (channel.message_encoding, schema.encoding) == ("json", "jsonschema"), channel.topic
                assert schema.name in MESSAGE_TYPES, channel.topic
                validators[channel.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
        decoded = 0
        for _schema, channel, _message, value in reader.iter_decoded_messages():
            if channel.id in validators:
                validators[channel.id].validate(value)
            decoded += 1
    assert decoded == sum(summary.statistics.channel_message_counts.values())
    keys = "humanfollow/robot1/"
    expected = {f"{keys}camera/frame": "rgbd_frame", f"{keys}camera/frame/color": "foxglove.CompressedImage",
                f"{keys}camera/frame/depth": "foxglove.RawImage",
                f"{keys}camera/frame/calibration": "foxglove.CameraCalibration",
                f"{keys}tracker/track": "target_track", f"{keys}tracker/track/annotations": "foxglove.ImageAnnotations",
                f"{keys}slam/pose": "robot_pose", f"{keys}slam/pose/pose": "foxglove.PoseInFrame",
                "/tf": "foxglove.FrameTransform", "/routes": "foxglove.SceneUpdate",
                f"{keys}camera/groundtruth": "ground_truth", f"{keys}tracker/health": "health"}
    assert {topic: seen.get(topic) for topic in expected} == expected


def _tracks(path: Path) -> list[TargetTrack]:
    return [m.decode(TargetTrack) for m in RecordingReader(path) if m.schema_name == "target_track"]


def test_replay_with_lossless_colour_reproduces_the_recorded_tracks_exactly(recordings) -> None:
    recorded = _tracks(recordings["rgb8"])
    assert len(recorded) >= SECONDS * 30 - 3 and any(t.pl == 0 for t in recorded)
    replayed = replay_through_tracker(recordings["rgb8"])
    fields = ("frame_seq", "box", "center", "depth_m", "psr", "psr_aver", "pl", "learned")
    assert [[getattr(t, f) for f in fields] for t in replayed] == [[getattr(t, f) for f in fields] for t in recorded]


def test_replay_of_the_jpeg_recording_reproduces_the_tracks(recordings) -> None:
    recorded = {t.frame_seq: t for t in _tracks(recordings["jpeg"])}
    replayed = {t.frame_seq: t for t in replay_through_tracker(recordings["jpeg"])}
    assert set(replayed) == set(recorded)
    same_pl = sum(replayed[s].pl == recorded[s].pl for s in recorded) / len(recorded)
    ious = [replayed[s].box.iou(recorded[s].box) for s in recorded]
    assert same_pl >= 0.95 and sum(ious) / len(ious) >= 0.9 and min(ious) >= 0.5, (same_pl, min(ious))
