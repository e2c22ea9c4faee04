"""One numpy array as a segment of bytes, and back: raw, JPEG or zstd (used by ``shared.codec``).

- ``RAW``: the C-order bytes, little-endian; decoded zero-copy with ``np.frombuffer`` on the
  received payload.
- ``JPEG``: an H×W×3 uint8 RGB image (lossy; for offboard links).
- ``ZSTD``: zstd-compressed C-order bytes (lossless; for depth on offboard links).

Decoding trusts nothing: the descriptor's dtype and shape, the segment's length, the JPEG's own
dimensions and the zstd frame's content size are all checked before any pixel is produced, so a
small hostile segment cannot make the decoder allocate more than ``max_bytes``. Every problem
raises ``DecodeError``; every decoded array is read-only.
"""

from __future__ import annotations

import math
import struct

import cv2
import numpy as np
import zstandard

RAW = 1
JPEG = 2
ZSTD = 3
ENCODINGS = frozenset({RAW, JPEG, ZSTD})

JPEG_QUALITY = 90
ZSTD_LEVEL = 1
ALLOWED_DTYPES = frozenset({"uint8", "uint16", "int32", "int64", "float32", "float64"})
_DTYPES = {name: np.dtype(name).newbyteorder("<") for name in ALLOWED_DTYPES}
_NAMES = {dtype: name for name, dtype in _DTYPES.items()}
"""Wire (little-endian) dtypes by name and back; dict look-ups, as ``dtype.name`` builds a string."""
MAX_NDIM = 4
_MAX_DIM = 1 << 31
_SOF_MARKERS = frozenset({0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF})


class DecodeError(ValueError):
    """The payload is not a valid message; the text says why."""


def encode_array(array: np.ndarray, compress: bool) -> tuple[int, str, tuple[int, ...], memoryview | bytes]:
    """``(encoding, dtype name, shape, body)``; a raw body is a view of the array, not a copy."""
    name = _NAMES.get(array.dtype)
    if name is None:
        if array.dtype.name not in ALLOWED_DTYPES:
            raise ValueError(f"arrays of dtype {array.dtype} cannot be sent (allowed: {sorted(ALLOWED_DTYPES)})")
        name = array.dtype.name
        array = array.astype(_DTYPES[name])  # big-endian input
    shape = array.shape
    if len(shape) > MAX_NDIM:
        raise ValueError(f"arrays of more than {MAX_NDIM} dimensions cannot be sent (shape {shape})")
    if not array.flags.c_contiguous:
        array = np.ascontiguousarray(array)
    if compress and name == "uint8" and len(shape) == 3 and shape[2] == 3:
        ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(array, cv2.COLOR_RGB2BGR),
                                [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not ok:
            raise ValueError(f"JPEG encoding failed for an array of shape {shape}")
        return JPEG, name, shape, jpeg.data.cast("B")
    flat = array.reshape(-1).view(np.uint8).data
    if compress:
        return ZSTD, name, shape, zstandard.ZstdCompressor(level=ZSTD_LEVEL).compress(flat)
    return RAW, name, shape, flat


def check_descriptor(encoding: int, dtype_name: object, shape: object,
                     max_bytes: int) -> tuple[np.dtype, tuple[int, ...]]:
    """The dtype and shape a descriptor claims, if they are allowed and fit in ``max_bytes``."""
    if encoding not in ENCODINGS:
        raise DecodeError(f"unknown array encoding (msgpack ext type) {encoding}")
    dtype = _DTYPES.get(dtype_name) if isinstance(dtype_name, str) else None
    if dtype is None:
        raise DecodeError(f"array dtype {dtype_name!r} is not allowed")
    if type(shape) is not list or len(shape) > MAX_NDIM or not all(type(n) is int and 0 <= n < _MAX_DIM for n in shape):
        raise DecodeError(f"bad array shape {shape!r}")
    size = math.prod(shape) * dtype.itemsize
    if size > max_bytes:
        raise DecodeError(f"array {dtype_name} {shape} of {size} bytes exceeds the limit of {max_bytes}")
    if encoding == JPEG and (dtype != np.uint8 or len(shape) != 3 or shape[2] != 3):
        raise DecodeError(f"JPEG array must be HxWx3 uint8, descriptor says {dtype_name} {shape}")
    return dtype, tuple(shape)


def jpeg_size(body: memoryview) -> tuple[int, int] | None:
    """(height, width) from a JPEG's start-of-frame marker, without decoding; None if not found."""
    if body[:2].tobytes() != b"\xff\xd8":
        return None
    position = 2
    while position + 4 <= len(body):
        if body[position] != 0xFF:
            return None
        marker = body[position + 1]
        if marker == 0xFF:  # fill byte
            position += 1
            continue
        if marker == 0x01 or 0xD0 <= marker <= 0xD8:  # markers without a length
            position += 2
            continue
        (length,) = struct.unpack_from(">H", body, position + 2)
        if marker in _SOF_MARKERS:
            if length < 7 or position + 9 > len(body):
                return None
            return struct.unpack_from(">HH", body, position + 5)
        position += 2 + length
    return None


def decode_array(encoding: int, dtype: np.dtype, shape: tuple[int, ...],
                 payload: bytes, offset: int, length: int) -> np.ndarray:
    """The array in ``payload[offset:offset + length]`` (bounds already checked), read-only."""
    count = math.prod(shape)
    expected = count * dtype.itemsize
    if encoding == RAW:
        if length != expected:
            raise DecodeError(f"array data has {length} bytes, {dtype} {list(shape)} needs {expected}")
        if count == 0:
            array = np.empty(shape, dtype)
            array.flags.writeable = False
            return array
        return np.frombuffer(payload, dtype, count, offset).reshape(shape)  # read-only: bytes
    body = memoryview(payload)[offset:offset + length]
    if encoding == JPEG:
        array = _decode_jpeg(body, shape)
    else:
        array = _decode_zstd(body, expected).view(dtype).reshape(shape)
    array.flags.writeable = False
    return array


def _decode_jpeg(body: memoryview, shape: tuple[int, ...]) -> np.ndarray:
    size = jpeg_size(body)
    if size != shape[:2]:
        raise DecodeError(f"JPEG data is not a {shape[0]}x{shape[1]} JPEG image "
                          f"({'no frame header found' if size is None else f'it is {size[0]}x{size[1]}'})")
    try:
        rgb = cv2.imdecode(np.frombuffer(body, np.uint8), cv2.IMREAD_COLOR_RGB)
    except cv2.error as exc:
        raise DecodeError(f"JPEG data does not decode: {exc}") from None
    if rgb is None or rgb.shape != shape:
        got = None if rgb is None else rgb.shape
        raise DecodeError(f"JPEG data does not decode to shape {shape} (got {got})")
    return rgb


def _decode_zstd(body: memoryview, expected: int) -> np.ndarray:
    try:
        claimed = zstandard.frame_content_size(body)
        if claimed not in (-1, expected):
            raise DecodeError(f"zstd array data claims {claimed} bytes, the descriptor needs {expected}")
        data = zstandard.ZstdDecompressor().decompress(body, max_output_size=expected)
    except zstandard.ZstdError as exc:
        raise DecodeError(f"zstd array data is corrupt: {exc}") from None
    if len(data) != expected:
        raise DecodeError(f"zstd array data has {len(data)} bytes, the descriptor needs {expected}")
    return np.frombuffer(data, np.uint8)
