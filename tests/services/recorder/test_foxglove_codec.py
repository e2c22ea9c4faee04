"""The Foxglove layout's pure core: every message type there and back, frames rebuilt from parts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory

from shared.codec import DecodeError
from shared.recording import foxglove_codec as fx
from shared.schemas import (
    Ack,
    Box,
    CameraIntrinsics,
    EnrolRequest,
    FaceGallery,
    GroundTruth,
    Health,
    PersonState,
    Reacquired,
    RGBDFrame,
    RobotPose,
    TargetInit,
    TargetPose,
    TargetTrack,
    VelocityCommand,
)

BOX = Box(x=1.25, y=2.0, w=30.0, h=40.5)
MESSAGES = [
    TargetInit(stamp_ns=1, seq=2, frame_seq=3, box=BOX, source="reid"),
    TargetTrack(stamp_ns=1, seq=2, frame_seq=3, track_id=4, box=BOX, center=(0.1 + 0.2, 1 / 3), depth_m=-1.0,
                psr=math.nan, psr_aver=math.inf, pl=2, learned=False, latency_ms=12.345678901234567),
    FaceGallery(stamp_ns=5, seq=0, person_id="p", embeddings=np.random.default_rng(1).random((3, 128), np.float32)),
    Reacquired(stamp_ns=1, seq=1, frame_seq=1, box=BOX, face_box=BOX, similarity=0.7071067811865476, depth_m=2.5),
    EnrolRequest(stamp_ns=1, seq=1, box=None), Ack(stamp_ns=1, seq=1, ok=True, detail="ü ✓"),
    RobotPose(stamp_ns=1, seq=1, x=1e-300, y=-0.0, yaw=3.141592653589793, covariance=tuple(range(9)), source="slam"),
    TargetPose(stamp_ns=1, seq=1, frame_seq=1, robot_x=1.0, robot_y=2.0, map_x=3.0, map_y=4.0, pl=0),
    VelocityCommand(stamp_ns=2**62, seq=1, linear=0.1, angular=-0.3, reason="following"),
    Health(stamp_ns=1, seq=1, service="tracker", state="degraded", frames_in=1, frames_out=2, dropped=3,
           rejected=4, detail="x"),
    GroundTruth(stamp_ns=1, seq=1, frame_seq=1, target_box=None, visible_fraction=0.25, target_distance_m=None,
                people=(PersonState(person_id="a", x=1.0, y=2.0, yaw=0.5, is_target=True),),
                robot=RobotPose(stamp_ns=1, seq=1, x=0.0, y=0.0, yaw=0.0, source="truth")),
]


@pytest.mark.parametrize("message", MESSAGES, ids=lambda m: m.type)
def test_json_items_read_back_bit_exactly(message) -> None:
    (item,) = fx.message_items("humanfollow/r/k", message, 7)
    assert item.is_json and item.schema_name == message.type and item.topic == "humanfollow/r/k"
    back = fx.from_json(item.schema_name, item.message)
    arrays = {"embeddings"} if isinstance(message, FaceGallery) else set()
    assert back.model_dump_json(exclude=arrays) == message.model_dump_json(exclude=arrays)  # NaN == NaN, floats by repr
    if isinstance(message, FaceGallery):
        assert back.embeddings.dtype == np.float32 and np.array_equal(back.embeddings, message.embeddings)


def frame(depth: bool = True) -> RGBDFrame:
    rng = np.random.default_rng(3)
    k = CameraIntrinsics(fx=500.0, fy=501.5, cx=80.25, cy=60.0, width=160, height=120, depth_scale=0.00025)
    return RGBDFrame(stamp_ns=1_234_567_890_123, seq=42, frame_id="cam", intrinsics=k,
                     rgb=rng.integers(0, 256, (120, 160, 3), dtype=np.uint8),
                     depth=rng.integers(0, 65536, (120, 160), dtype=np.uint16) if depth else None)


def _decode_parts(items: list[fx.Item]) -> dict[str, object]:
    """The images as mcap's protobuf decoder gives them (what a reader of the file sees)."""
    factory = DecoderFactory()
    out = {}
    for number, item in enumerate(items):
        if item.is_json:
            continue
        sdk = type(item.message).get_schema()
        schema = Schema(id=number + 1, name=sdk.name, encoding=sdk.encoding, data=sdk.data)
        out[item.topic.rsplit("/", 1)[1]] = factory.decoder_for("protobuf", schema)(item.message.encode())
    return out


@pytest.mark.parametrize(("depth", "depth_format"), [(True, "png"), (True, "16UC1"), (False, "png")])
def test_a_frame_with_lossless_colour_is_rebuilt_exactly(depth, depth_format) -> None:
    original = frame(depth)
    items = fx.message_items("k/camera/frame", original, 9, color="rgb8", depth=depth_format)
    names = [i.schema_name for i in items]
    depth_schema = "foxglove.CompressedImage" if depth_format == "png" else "foxglove.RawImage"
    assert names == ["rgbd_frame", "foxglove.RawImage"] + ([depth_schema] if depth else []) + [
        "foxglove.CameraCalibration"]
    parts = _decode_parts(items)
    assembler = fx.FrameAssembler()
    assembler.meta("k/camera/frame", items[0].message)
    done = assembler.part("k/camera/frame", fx.COLOR, parts[fx.COLOR])
    if depth:
        assert done is None
        done = assembler.part("k/camera/frame", fx.DEPTH, parts[fx.DEPTH])
    assert done is not None and assembler.incomplete == 0
    rebuilt = fx.build_frame(done[1])
    assert rebuilt.model_dump(exclude={"rgb", "depth"}) == original.model_dump(exclude={"rgb", "depth"})
    assert np.array_equal(rebuilt.rgb, original.rgb)
    assert (rebuilt.depth is None) if not depth else np.array_equal(rebuilt.depth, original.depth)
    calibration = parts[fx.CALIBRATION]
    assert list(calibration.K) == [500.0, 0.0, 80.25, 0.0, 501.5, 60.0, 0.0, 0.0, 1.0]


def test_jpeg_colour_is_close_and_a_missing_part_is_counted() -> None:
    smooth = frame().model_copy(update={"rgb": np.tile(np.arange(160, dtype=np.uint8)[None, :, None], (120, 1, 3))})
    items = fx.message_items("k", smooth, 9, color="jpeg", quality=90)
    parts = _decode_parts(items)
    assert parts[fx.COLOR].format == "jpeg"
    assembler = fx.FrameAssembler()
    assembler.meta("k", items[0].message)
    assert assembler.part("k", fx.COLOR, parts[fx.COLOR]) is None
    rebuilt = fx.build_frame(assembler.part("k", fx.DEPTH, parts[fx.DEPTH])[1])
    assert np.abs(rebuilt.rgb.astype(int) - smooth.rgb).mean() < 2.0
    assembler.meta("k", items[0].message)
    assert assembler.meta("k", items[0].message) is None  # the first one's images never came
    assert assembler.incomplete == 1
    assert assembler.part("k", fx.COLOR, parts[fx.COLOR], (7, 3)) is None  # its depth image was lost
    key, depthless = assembler.meta("k", items[0].message)
    assert key == "k" and depthless["record"] == (7, 3) and assembler.depth_lost == 1
    assert fx.build_frame(depthless).depth is None
    assert assembler.part("k", fx.COLOR, parts[fx.COLOR]) is None
    assert [k for k, _ in assembler.finish()] == ["k"] and assembler.depth_lost == 2


def test_malformed_parts_are_decode_errors() -> None:
    items = fx.message_items("k", frame(), 9, color="rgb8", depth="16UC1")
    parts = _decode_parts(items)
    parts[fx.DEPTH].data = parts[fx.DEPTH].data[:100]
    meta = {"meta": __import__("json").loads(items[0].message), fx.COLOR: parts[fx.COLOR], fx.DEPTH: parts[fx.DEPTH]}
    with pytest.raises(DecodeError, match="too short"):
        fx.build_frame(meta)
    with pytest.raises(DecodeError):
        fx.from_json("target_track", b'{"type": "target_track"')
    with pytest.raises(DecodeError):
        fx.from_json("no_such_type", b"{}")
