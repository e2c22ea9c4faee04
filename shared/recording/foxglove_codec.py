"""The project's messages in Foxglove's well-known schemas, and back (pure: no I/O).

A bus message on key ``K`` becomes one or more MCAP messages ("items"):

- every message: topic ``K``, encoding ``json``, schema name = the message ``type``, schema = the
  pydantic model's JSON schema. Its floats are written with Python's ``repr`` (shortest round
  trip), so they read back bit-exactly; Foxglove plots them (``K.psr``, ``K.pl``, ``K.linear`` ...).
- an ``RGBDFrame`` is that JSON without its arrays (``rgbd_frame``: stamp, seq, intrinsics,
  ``has_depth``), followed by ``K/color`` (``foxglove.CompressedImage`` JPEG, or a lossless
  ``foxglove.RawImage`` rgb8), ``K/depth`` (lossless: ``foxglove.CompressedImage`` 16-bit PNG,
  or ``foxglove.RawImage`` 16UC1 packed by the MCAP chunk compression) and ``K/calibration``
  (``foxglove.CameraCalibration``).

``FrameAssembler`` joins the parts of a frame again (by key and capture stamp). Everything but
a JPEG colour image reads back exactly; ``shared.recording.foxglove_view`` adds the derived
channels (box annotations, poses, routes) that only a viewer needs.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import cache
from typing import Any, Literal

import cv2
import numpy as np
from foxglove.messages import CameraCalibration, CompressedImage, RawImage, Timestamp

from shared.arrays import ArraySpec
from shared.codec import MESSAGE_TYPES, DecodeError
from shared.schemas import CameraIntrinsics, Message, RGBDFrame, message_type

ColorFormat = Literal["jpeg", "rgb8"]
DepthFormat = Literal["png", "16UC1"]
PNG_DEPTH = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_SUB,
             cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_RLE]
"""For ``--depth png``: the SUB filter predicts each pixel from its left neighbour, which zstd
alone cannot do; higher zlib levels and the other filters gained nothing (measured on the
simulator's depth before it had a disparity grid; sizes and the default in docs/recordings.md)."""
FRAME_TYPE = "rgbd_frame"
COLOR, DEPTH, CALIBRATION = "color", "depth", "calibration"
_ARRAY_FIELDS = ("rgb", "depth")


@dataclass(frozen=True)
class Item:
    """One MCAP/WebSocket message: a Foxglove message object, or JSON bytes with their schema."""

    topic: str
    schema_name: str
    message: Any
    """a ``foxglove.messages`` object, or the JSON text (bytes) of a ``json`` item"""
    log_time_ns: int

    @property
    def is_json(self) -> bool:
        return isinstance(self.message, bytes)


def timestamp(stamp_ns: int) -> Timestamp:
    return Timestamp(sec=stamp_ns // 1_000_000_000, nsec=stamp_ns % 1_000_000_000)


def stamp_of(stamp: Any) -> int:
    """ns of a decoded protobuf ``Timestamp`` (or a ``foxglove.messages.Timestamp``)."""
    if hasattr(stamp, "seconds"):  # google.protobuf.Timestamp, as mcap's protobuf decoder gives it
        return int(stamp.seconds) * 1_000_000_000 + int(stamp.nanos)
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nsec)


def _finite_or_str(value: Any) -> Any:
    """JSON has no NaN/inf: written as strings "nan"/"inf"/"-inf" (pydantic reads them back)."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: _finite_or_str(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite_or_str(v) for v in value]
    if isinstance(value, np.ndarray):
        return _finite_or_str(value.tolist())
    return value


def to_json(message: Message, exclude: tuple[str, ...] = ()) -> bytes:
    data = message.model_dump(exclude=set(exclude))
    return json.dumps(_finite_or_str(data), separators=(",", ":")).encode()


@cache
def json_schema(schema_name: str) -> bytes:
    """The JSON schema of a message type (a frame's without its arrays, plus ``has_depth``)."""
    schema = MESSAGE_TYPES[schema_name].model_json_schema()
    if schema_name == FRAME_TYPE:
        for name in _ARRAY_FIELDS:
            schema["properties"].pop(name, None)
        schema["required"] = [r for r in schema.get("required", []) if r not in _ARRAY_FIELDS]
        schema["properties"]["has_depth"] = {"type": "boolean", "description": "a depth image follows"}
        schema["description"] = "RGBDFrame metadata; the images are on <topic>/color and <topic>/depth"
    return json.dumps(schema).encode()


def from_json(schema_name: str, data: bytes | str) -> Message:
    """A message of ``schema_name`` from its JSON item (any problem is a ``DecodeError``)."""
    model = MESSAGE_TYPES.get(schema_name)
    if model is None or schema_name == FRAME_TYPE:
        raise DecodeError(f"not a JSON-recorded message type: {schema_name!r}")
    try:
        values = _floats_back(json.loads(data))
        for name, dtype in _array_fields(model).items():
            if isinstance(values, dict) and isinstance(values.get(name), list):
                values[name] = np.asarray(values[name], dtype=dtype)
        return model.model_validate(values)
    except ValueError as error:  # json.JSONDecodeError and pydantic.ValidationError are ValueErrors
        raise DecodeError(f"{schema_name}: {error}") from None


@cache
def _array_fields(model: type[Message]) -> dict[str, str]:
    """name -> dtype of a model's numpy array fields (``shared.arrays.array_field``)."""
    found = {}
    for name, info in model.model_fields.items():
        for meta in info.metadata:
            spec = getattr(getattr(meta, "func", None), "__self__", None)
            if isinstance(spec, ArraySpec):
                found[name] = spec.dtype
    return found


def _floats_back(value: Any) -> Any:
    if value in ("nan", "inf", "-inf"):
        return float(value)
    if isinstance(value, dict):
        return {k: _floats_back(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_floats_back(v) for v in value]
    return value


def calibration(intrinsics: CameraIntrinsics, stamp_ns: int, frame_id: str) -> CameraCalibration:
    k = intrinsics
    return CameraCalibration(
        timestamp=timestamp(stamp_ns), frame_id=frame_id, width=k.width, height=k.height,
        distortion_model="plumb_bob", D=[0.0] * 5, K=[k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
        R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        P=[k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0])


def color_image(rgb: np.ndarray, stamp_ns: int, frame_id: str, color: ColorFormat, quality: int) -> Any:
    if color == "jpeg":
        ok, data = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
        if not ok:
            raise ValueError("JPEG encoding failed")
        return CompressedImage(timestamp=timestamp(stamp_ns), frame_id=frame_id, format="jpeg", data=data.tobytes())
    h, w = rgb.shape[:2]
    return RawImage(timestamp=timestamp(stamp_ns), frame_id=frame_id, width=w, height=h, encoding="rgb8",
                    step=w * 3, data=np.ascontiguousarray(rgb).tobytes())


def depth_image(depth: np.ndarray, stamp_ns: int, frame_id: str, depth_format: DepthFormat = "16UC1") -> Any:
    if depth_format == "png":
        ok, data = cv2.imencode(".png", depth, PNG_DEPTH)
        if not ok:
            raise ValueError("PNG encoding failed")
        return CompressedImage(timestamp=timestamp(stamp_ns), frame_id=frame_id, format="png", data=data.tobytes())
    h, w = depth.shape
    little = np.ascontiguousarray(depth, dtype="<u2")
    return RawImage(timestamp=timestamp(stamp_ns), frame_id=frame_id, width=w, height=h, encoding="16UC1",
                    step=w * 2, data=little.tobytes())


def message_items(key: str, message: Message, log_time_ns: int, color: ColorFormat = "jpeg",
                  quality: int = 75, depth: DepthFormat = "16UC1") -> list[Item]:
    """The items that record ``message`` (published on ``key``) exactly, colour aside."""
    if not isinstance(message, RGBDFrame):
        return [Item(key, message_type(message), to_json(message), log_time_ns)]
    meta = json.loads(to_json(message, exclude=_ARRAY_FIELDS))
    meta["has_depth"] = message.depth is not None
    items = [Item(key, FRAME_TYPE, json.dumps(meta, separators=(",", ":")).encode(), log_time_ns),
             Item(f"{key}/{COLOR}", "", color_image(message.rgb, message.stamp_ns, message.frame_id, color, quality),
                  log_time_ns)]
    if message.depth is not None:
        items.append(Item(f"{key}/{DEPTH}", "",
                          depth_image(message.depth, message.stamp_ns, message.frame_id, depth), log_time_ns))
    items.append(Item(f"{key}/{CALIBRATION}", "", calibration(message.intrinsics, message.stamp_ns, message.frame_id),
                      log_time_ns))
    return [item if item.schema_name else Item(item.topic, _schema_name(item.message), item.message, log_time_ns)
            for item in items]


def channel_for(item: Item, context: Any) -> Any:
    """A foxglove-sdk channel for ``item``'s topic in ``context`` (an MCAP file's or the live
    server's): JSON with the message's JSON schema, or protobuf with the Foxglove schema."""
    import foxglove  # the SDK's native module: only where a channel is made

    if item.is_json:
        schema = foxglove.Schema(name=item.schema_name, encoding="jsonschema", data=json_schema(item.schema_name))
        return foxglove.Channel(item.topic, schema=schema, message_encoding="json", context=context)
    return foxglove.Channel(item.topic, schema=type(item.message).get_schema(), message_encoding="protobuf",
                            context=context)


def _schema_name(message: Any) -> str:
    return type(message).get_schema().name


def decode_color(image: Any) -> np.ndarray:
    """RGB array of a decoded ``CompressedImage`` (jpeg/png) or ``RawImage`` (rgb8/bgr8)."""
    if hasattr(image, "format"):
        bgr = cv2.imdecode(np.frombuffer(image.data, np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            raise DecodeError(f"undecodable {image.format} colour image")
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    if image.encoding not in ("rgb8", "bgr8"):
        raise DecodeError(f"colour image encoding {image.encoding!r} is not rgb8/bgr8")
    rgb = _raw_array(image, np.uint8, 3)
    return rgb if image.encoding == "rgb8" else np.ascontiguousarray(rgb[..., ::-1])


def decode_depth(image: Any) -> np.ndarray:
    if hasattr(image, "format"):
        if image.format != "png":
            raise DecodeError(f"depth format {image.format!r} is not png (16-bit, lossless)")
        depth = cv2.imdecode(np.frombuffer(image.data, np.uint8), cv2.IMREAD_UNCHANGED)
        if depth is None or depth.dtype != np.uint16 or depth.ndim != 2:
            raise DecodeError("undecodable or not a 16-bit single-channel PNG depth image")
        return depth
    if image.encoding not in ("16UC1", "mono16"):
        raise DecodeError(f"depth encoding {image.encoding!r} is not 16UC1")
    return _raw_array(image, np.dtype(">u2" if getattr(image, "is_bigendian", False) else "<u2"), 1)


def _raw_array(image: Any, dtype: np.dtype | type, channels: int) -> np.ndarray:
    dtype = np.dtype(dtype)
    row = image.width * channels * dtype.itemsize
    if image.step < row or len(image.data) < image.step * image.height:
        raise DecodeError(f"{image.encoding} image of {len(image.data)} bytes is too short "
                          f"for {image.width}x{image.height}, step {image.step}")
    rows = np.frombuffer(image.data, np.uint8, image.step * image.height).reshape(image.height, image.step)
    pixels = rows[:, :row].copy().view(dtype).reshape(image.height, image.width, channels)
    pixels = pixels.astype(dtype.newbyteorder("="), copy=False)
    return pixels[..., 0] if channels == 1 else pixels


class FrameAssembler:
    """Joins a frame's JSON metadata and its images (decoded lazily) back into an ``RGBDFrame``.

    A frame whose depth image was lost (its chunk destroyed) while its metadata and colour image
    arrived is not thrown away: when the next frame of its key starts, or the file ends, it is
    handed out without its depth (``depth_lost``), as a camera without depth would send it.
    """

    def __init__(self) -> None:
        self._pending: dict[str, dict[str, Any]] = {}
        self.incomplete = 0
        """frames whose metadata or colour image did not arrive (a damaged chunk): skipped"""
        self.depth_lost = 0
        """frames handed out without the depth image they had (a damaged chunk)"""

    def meta(self, key: str, data: bytes) -> tuple[str, dict[str, Any]] | None:
        """Start a frame; returns the previous frame of ``key`` if only its depth image was missing."""
        previous = self._pending.pop(key, None)
        try:
            meta = json.loads(data)
        except ValueError:
            meta = None
            self.incomplete += 1
        if meta is not None:
            self._pending[key] = {"meta": meta}
        return self._without_depth(key, previous)

    def part(self, key: str, part: str, image: Any,
             record: tuple[int, int] = (0, 0)) -> tuple[str, dict[str, Any]] | None:
        """Add an image (``record``: its MCAP log time and sequence, kept from the colour image);
        returns (key, parts) once the frame is whole."""
        frame = self._pending.get(key)
        if frame is None or stamp_of(image.timestamp) != frame["meta"].get("stamp_ns"):
            self.incomplete += 1
            return None
        frame[part] = image
        if part == COLOR:
            frame["record"] = record
        needs_depth = bool(frame["meta"].get("has_depth"))
        if COLOR in frame and (DEPTH in frame or not needs_depth):
            del self._pending[key]
            return key, frame
        return None

    def finish(self) -> list[tuple[str, dict[str, Any]]]:
        """At the end of the file: the frames that lost only their depth image (the rest are counted)."""
        pending, self._pending = self._pending, {}
        return [done for key, frame in pending.items() if (done := self._without_depth(key, frame)) is not None]

    def _without_depth(self, key: str, frame: dict[str, Any] | None) -> tuple[str, dict[str, Any]] | None:
        if frame is None:
            return None
        if COLOR not in frame:
            self.incomplete += 1
            return None
        self.depth_lost += 1
        return key, frame


def build_frame(parts: dict[str, Any]) -> RGBDFrame:
    """The ``RGBDFrame`` of assembled parts (decodes the images; ``DecodeError`` on any problem)."""
    meta = _floats_back({k: v for k, v in parts["meta"].items() if k != "has_depth"})
    meta["rgb"] = decode_color(parts[COLOR])
    if DEPTH in parts:
        meta["depth"] = decode_depth(parts[DEPTH])
    try:
        return RGBDFrame.model_validate(meta)
    except ValueError as error:
        raise DecodeError(f"{FRAME_TYPE}: {error}") from None
