"""The codec-v2 byte layout: envelope, header, array descriptors and segments, and its abuse."""

from __future__ import annotations

import cv2
import msgpack
import numpy as np
import pytest
import zstandard
from hypothesis import given, settings
from hypothesis import strategies as st

from shared.arraycodec import JPEG, RAW, ZSTD, jpeg_size
from shared.codec import CODEC_VERSION, ENVELOPE, MAGIC, SEGMENT_ALIGN, DecodeError, decode, encode, peek_header
from shared.schemas import CameraIntrinsics, FaceGallery, RGBDFrame
from tests.shared.payloads import align, assemble, build, descriptor

SMALL = CameraIntrinsics(fx=50.0, fy=50.0, cx=4.0, cy=3.0, width=8, height=6)
RGB = np.arange(6 * 8 * 3, dtype=np.uint8).reshape(6, 8, 3)
DEPTH = np.arange(48, dtype=np.uint16).reshape(6, 8)
FRAME = RGBDFrame(stamp_ns=5, seq=1, intrinsics=SMALL, rgb=RGB, depth=DEPTH)
FIELDS = FRAME.model_dump()


def frame_with(rgb: msgpack.ExtType, depth: msgpack.ExtType | None, area: bytes, **envelope) -> bytes:
    return assemble({**FIELDS, "rgb": rgb, "depth": depth}, area, **envelope)


RGB_AT_0 = descriptor(RAW, "uint8", [6, 8, 3], 0, 144)
DEPTH_AT = align(144)
AREA = RGB.tobytes() + bytes(DEPTH_AT - 144) + DEPTH.tobytes()


def test_encoder_matches_the_documented_layout() -> None:
    payload = encode(FRAME)
    magic, version, header_length = ENVELOPE.unpack_from(payload)
    assert (magic, version) == (MAGIC, CODEC_VERSION) and payload[0] == 0xC1
    start = align(ENVELOPE.size + header_length)
    assert start % SEGMENT_ALIGN == 0
    assert payload[start:] == AREA
    assert payload == build(FIELDS)  # the independent writer agrees byte for byte
    assert len(encode(FaceGallery(stamp_ns=1, seq=1, person_id="p", embeddings=np.ones((2, 3), np.float32)))) % 4 == 0


def test_hand_built_layout_decodes() -> None:
    frame = decode(frame_with(RGB_AT_0, descriptor(RAW, "uint16", [6, 8], DEPTH_AT, 96), AREA), RGBDFrame)
    assert np.array_equal(frame.rgb, RGB) and np.array_equal(frame.depth, DEPTH)


def _jpeg(shape: tuple[int, int]) -> bytes:
    return cv2.imencode(".jpg", np.zeros((*shape, 3), np.uint8))[1].tobytes()


BAD_LAYOUTS = {
    "segment past the end": (frame_with(descriptor(RAW, "uint8", [6, 8, 3], 0, 10_000), None, RGB.tobytes()),
                             r"array segment \[0, 10000\) runs past the end of the payload \(144 segment bytes\)"),
    "segments but no area": (frame_with(RGB_AT_0, None, b""), "runs past the end"),
    "overlapping segments": (frame_with(RGB_AT_0, descriptor(RAW, "uint16", [6, 8], 64, 96), AREA),
                             "must start at 192, after the previous one"),
    "out of order": (frame_with(descriptor(RAW, "uint8", [6, 8, 3], 192, 144),
                                descriptor(RAW, "uint16", [6, 8], 0, 96), bytes(192) + RGB.tobytes()),
                     "at offset 192 must start at 0"),
    "gap between segments": (frame_with(RGB_AT_0, descriptor(RAW, "uint16", [6, 8], 256, 96), AREA + bytes(64)),
                             "at offset 256 must start at 192"),
    "negative offset": (frame_with(descriptor(RAW, "uint8", [6, 8, 3], -64, 144), None, AREA), "must start at 0"),
    "negative length": (frame_with(descriptor(RAW, "uint8", [6, 8, 3], 0, -1), None, AREA), "integers >= 0"),
    "boolean offset": (frame_with(descriptor(RAW, "uint8", [6, 8, 3], False, 144), None, AREA), "integers >= 0"),
    "bytes after the last segment": (frame_with(RGB_AT_0, None, RGB.tobytes() + b"x"),
                                     "1 bytes after its last segment"),
    "length differs from shape": (frame_with(descriptor(RAW, "uint8", [6, 8, 3], 0, 140), None, RGB.tobytes()[:140]),
                                  "array data has 140 bytes, uint8 \\[6, 8, 3\\] needs 144"),
    "descriptor not a list": (frame_with(msgpack.ExtType(RAW, msgpack.packb({"a": 1})), None, b""),
                              "descriptor must be \\[dtype, shape, offset, length\\]"),
    "descriptor garbage": (frame_with(msgpack.ExtType(RAW, b"\xc1\xc1"), None, b""), "bad array descriptor"),
    "unknown encoding": (frame_with(descriptor(9, "uint8", [6, 8, 3], 0, 144), None, RGB.tobytes()),
                         "unknown array encoding \\(msgpack ext type\\) 9"),
    "dtype not allowed": (frame_with(descriptor(RAW, "object", [6, 8, 3], 0, 144), None, RGB.tobytes()),
                          "dtype 'object' is not allowed"),
    "shape too large": (frame_with(descriptor(RAW, "uint8", [1 << 30] * 4, 0, 144), None, RGB.tobytes()),
                        "exceeds the limit"),
    "shape not ints": (frame_with(descriptor(RAW, "uint8", [6, "8", 3], 0, 144), None, RGB.tobytes()),
                       "bad array shape"),
    "wrong magic": (frame_with(RGB_AT_0, None, RGB.tobytes(), magic=b"\xc1HG"), "not a humanfollow payload"),
    "future codec": (frame_with(RGB_AT_0, None, RGB.tobytes(), version=CODEC_VERSION + 1),
                     f"codec version {CODEC_VERSION + 1} is not supported"),
    "codec v1 payload": (msgpack.packb({**FIELDS, "rgb": None, "depth": None}),
                         "plain msgpack map \\(codec version 1\\)"),
    "header length past the end": (frame_with(RGB_AT_0, None, b"", header_length=1 << 20), "header of 1048576 bytes"),
    "header length cut short": (frame_with(RGB_AT_0, None, RGB.tobytes(), header_length=40),
                                "not a msgpack message header"),
    "JPEG of another size": (frame_with(descriptor(JPEG, "uint8", [6, 8, 3], 0, len(_jpeg((4, 4)))), None,
                                        _jpeg((4, 4))),
                             "not a 6x8 JPEG image \\(it is 4x4\\)"),
    "JPEG empty": (frame_with(descriptor(JPEG, "uint8", [6, 8, 3], 0, 0), descriptor(RAW, "uint16", [6, 8], 0, 96),
                              DEPTH.tobytes()), "no frame header found"),
    "JPEG not RGB": (frame_with(descriptor(JPEG, "uint16", [6, 8], 0, 4), None, b"\xff\xd8\xff\xd9"), "HxWx3 uint8"),
    "JPEG body corrupt": (frame_with(descriptor(JPEG, "uint8", [6, 8, 3], 0, 200), None, _jpeg((6, 8))[:200]),
                          "JPEG data does not decode"),
    "zstd size lie": (frame_with(RGB_AT_0, descriptor(ZSTD, "uint16", [6, 8], DEPTH_AT, 13),
                                 RGB.tobytes() + bytes(DEPTH_AT - 144) + zstandard.compress(bytes(10))),
                      "zstd array data claims 10 bytes, the descriptor needs 96"),
    "zstd corrupt": (frame_with(RGB_AT_0, descriptor(ZSTD, "uint16", [6, 8], DEPTH_AT, 5),
                                RGB.tobytes() + bytes(DEPTH_AT - 144) + b"\x28\xb5\x2f\xfd\x00"),
                     "zstd array data is corrupt"),
}


@pytest.mark.parametrize("name", BAD_LAYOUTS)
def test_bad_layouts_raise_decode_error_saying_why(name: str) -> None:
    payload, reason = BAD_LAYOUTS[name]
    with pytest.raises(DecodeError, match=reason):
        decode(payload)


@pytest.mark.parametrize("name", ["segment past the end", "overlapping segments", "bytes after the last segment",
                                  "unknown encoding", "future codec"])
def test_peek_header_checks_the_layout_too(name: str) -> None:
    payload, reason = BAD_LAYOUTS[name]
    with pytest.raises(DecodeError, match=reason):
        peek_header(payload)


def test_decoded_array_larger_than_the_limit_is_refused_before_decompressing() -> None:
    bomb = zstandard.compress(bytes(60 * 80 * 3))
    payload = frame_with(descriptor(ZSTD, "uint8", [60, 80, 3], 0, len(bomb)), None, bomb)
    assert len(payload) < 1000
    with pytest.raises(DecodeError, match="uint8 \\[60, 80, 3\\] of 14400 bytes exceeds the limit of 1000"):
        decode(payload, max_bytes=1000)


def test_jpeg_size_reads_the_frame_header() -> None:
    assert jpeg_size(memoryview(_jpeg((37, 51)))) == (37, 51)
    assert jpeg_size(memoryview(b"\xff\xd8\xff\xe0\x00\x10" + bytes(14))) is None
    assert jpeg_size(memoryview(b"not a jpeg")) is None


segment_descriptor = st.builds(
    descriptor, st.sampled_from([RAW, JPEG, ZSTD, 0, 7]), st.sampled_from(["uint8", "uint16", "float32", "bool"]),
    st.lists(st.integers(-2, 1 << 33), max_size=5), st.integers(-100, 1 << 20), st.integers(-5, 1 << 20))


@settings(max_examples=500, deadline=None)
@given(st.lists(segment_descriptor, min_size=1, max_size=3), st.binary(max_size=600), st.booleans())
def test_any_descriptors_over_any_area_give_a_message_or_decode_error(
        descriptors: list[msgpack.ExtType], area: bytes, with_real_data: bool) -> None:
    """Lying descriptors over random (or real) segment bytes: DecodeError or a valid message."""
    header = {**FIELDS, "rgb": descriptors[0], "depth": descriptors[1] if len(descriptors) > 1 else None}
    if len(descriptors) > 2:
        header["extra"] = descriptors[2]
    payload = assemble(header, AREA + area if with_real_data else area)
    try:
        frame = decode(payload, RGBDFrame, max_bytes=1 << 20)
    except DecodeError:
        return
    assert frame.rgb.shape == (6, 8, 3) and not frame.rgb.flags.writeable


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 6), st.integers(1, 40), st.booleans())
def test_embeddings_of_any_size_round_trip(rows: int, width: int, compress: bool) -> None:
    embeddings = np.random.default_rng(rows * 41 + width).standard_normal((rows, width)).astype(np.float32)
    gallery = FaceGallery(stamp_ns=1, seq=2, person_id="p", embeddings=embeddings)
    decoded = decode(encode(gallery, compress=compress), FaceGallery)
    assert np.array_equal(decoded.embeddings, embeddings) and not decoded.embeddings.flags.writeable


@settings(max_examples=300, deadline=None)
@given(st.integers(0, (1 << 32) - 1), st.booleans())
def test_any_header_length_in_the_envelope_gives_decode_error_or_the_message(length: int, compress: bool) -> None:
    payload = bytearray(encode(FRAME, compress=compress))
    true_length = ENVELOPE.unpack_from(payload)[2]
    ENVELOPE.pack_into(payload, 0, MAGIC, CODEC_VERSION, length)
    try:
        frame = decode(bytes(payload), RGBDFrame)
    except DecodeError:
        return
    assert length == true_length and np.array_equal(frame.depth, DEPTH)
