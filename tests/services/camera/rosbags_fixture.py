"""Write small ROS 1 / ROS 2 bags with colour, depth and CameraInfo, using rosbags' writers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from tests.services.camera.fixtures import HEIGHT, WIDTH, depth_pattern, pattern

K = (40.0, 0.0, 30.0, 0.0, 41.0, 22.0, 0.0, 0.0, 1.0)


def _header(store, stamp_ns: int, ros1: bool):
    types = store.types
    time = types["builtin_interfaces/msg/Time"](sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
    if ros1:
        return types["std_msgs/msg/Header"](seq=0, stamp=time, frame_id="camera")
    return types["std_msgs/msg/Header"](stamp=time, frame_id="camera")


def _image(store, stamp_ns: int, ros1: bool, encoding: str, pixels: np.ndarray, pad: int = 0):
    height, width = pixels.shape[:2]
    row = pixels.reshape(height, -1).view(np.uint8)
    if pad:
        row = np.hstack([row, np.zeros((height, pad), np.uint8)])
    return store.types["sensor_msgs/msg/Image"](
        header=_header(store, stamp_ns, ros1), height=height, width=width, encoding=encoding,
        is_bigendian=0, step=row.shape[1], data=np.ascontiguousarray(row).reshape(-1))


def _info(store, stamp_ns: int, ros1: bool):
    roi = store.types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    fields = dict(header=_header(store, stamp_ns, ros1), height=HEIGHT, width=WIDTH, distortion_model="plumb_bob",
                  binning_x=0, binning_y=0, roi=roi)
    arrays = {"D": np.zeros(5), "K": np.array(K), "R": np.eye(3).reshape(-1), "P": np.zeros(12)}
    fields.update({(name if ros1 else name.lower()): value for name, value in arrays.items()})
    return store.types["sensor_msgs/msg/CameraInfo"](**fields)


def make_bag(path: Path, *, ros1: bool = False, storage: str = "sqlite3", frames: int = 4,
             depth_encoding: str | None = "16UC1", depth_offset_ns: int = 3_000_000,
             colour_encoding: str = "rgb8", pad: int = 0) -> Path:
    """Colour at 30 Hz on /camera/color/image_raw, depth ``depth_offset_ns`` later, CameraInfo once."""
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
    if ros1:
        writer = Writer1(path)
    else:
        writer = Writer2(path, version=9,
                         storage_plugin=StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3)
    with writer:
        kw = {"typestore": store}
        colour = writer.add_connection("/camera/color/image_raw", "sensor_msgs/msg/Image", **kw)
        info = writer.add_connection("/camera/color/camera_info", "sensor_msgs/msg/CameraInfo", **kw)
        depth = writer.add_connection("/camera/aligned_depth_to_color/image_raw", "sensor_msgs/msg/Image", **kw) \
            if depth_encoding else None
        base = 1_700_000_000_000_000_000
        writer.write(info, base, serialize(_info(store, base, ros1), "sensor_msgs/msg/CameraInfo"))
        for index in range(frames):
            stamp = base + index * 33_333_333
            rgb = pattern(index)
            pixels = rgb[:, :, ::-1] if colour_encoding == "bgr8" else rgb
            writer.write(colour, stamp + 1000,
                         serialize(_image(store, stamp, ros1, colour_encoding, np.ascontiguousarray(pixels), pad),
                                   "sensor_msgs/msg/Image"))
            if depth is not None:
                mm = depth_pattern(index)
                pixels = np.where(mm > 0, mm.astype(np.float32) / 1000.0, np.nan).astype(np.float32) \
                    if depth_encoding == "32FC1" else mm
                writer.write(depth, stamp + depth_offset_ns + 1000,
                             serialize(_image(store, stamp + depth_offset_ns, ros1, depth_encoding, pixels),
                                       "sensor_msgs/msg/Image"))
    return path
