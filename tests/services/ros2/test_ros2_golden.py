"""Golden wire tests: keys, attachment, liveliness tokens and CDR bytes against ros2-wire.md.

Expected bytes are written out here from the documented layout (XCDR1 little endian: the
4-byte header ``00 01 00 00``, then fields aligned to their size relative to the byte after the
header; strings as uint32 length including the NUL, then the bytes), independently of rosbags.
"""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
import zenoh.ext

from services.ros2 import cdr, mapping, names
from services.ros2.frames import FrameAssembler
from shared.schemas import TargetPose, VelocityCommand

HEADER = b"\x00\x01\x00\x00"
TWIST_HASH = "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
DOC_HASHES = {  # ../shared/docs/ros2-wire.md §3.1
    cdr.TWIST: TWIST_HASH,
    cdr.TWIST_STAMPED: "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64",
    cdr.ODOMETRY: "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
    cdr.POSE_COV_STAMPED: "RIHS01_26432f9803e43727d3c8f668d1fdb3c630f548af631e2f4e31382371bfea3b6e",
    cdr.POSE_STAMPED: "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
    cdr.IMAGE: "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47",
    cdr.COMPRESSED_IMAGE: "RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a",
    cdr.CAMERA_INFO: "RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275",
    cdr.TF_MESSAGE: "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
}
ZID = "e64021fc0d7d4b3a9b5e2c1f0a3d628a"
STAMP_NS = 1_700_000_123_456_789_012


def cdr_string(text: str) -> bytes:
    raw = text.encode() + b"\x00"
    return struct.pack("<I", len(raw)) + raw


def pad(body: bytes, alignment: int) -> bytes:
    """Pad ``body`` (the bytes after the header) to ``alignment``."""
    return body + b"\x00" * (-len(body) % alignment)


def ros_header(stamp_ns: int, frame_id: str) -> bytes:
    return struct.pack("<iI", stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000) + cdr_string(frame_id)


# --- keys -----------------------------------------------------------------------------------------
def test_twist_on_cmd_vel_in_domain_0_has_the_documented_key():
    topic = names.fully_qualified("cmd_vel")
    key = names.rmw_data_key(0, topic, cdr.TWIST, cdr.hash_segment(cdr.TWIST, "jazzy"))
    assert key == f"0/cmd_vel/geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}"


def test_namespace_humble_subscription_and_bridge_keys():
    topic = names.fully_qualified("cmd_vel", "/robot1")
    assert topic == "/robot1/cmd_vel"
    assert names.rmw_data_key(0, topic, cdr.TWIST, TWIST_HASH).startswith("0/robot1/cmd_vel/geometry_msgs::")
    assert names.rmw_data_key(7, topic, cdr.TWIST, cdr.hash_segment(cdr.TWIST, "humble")) == \
        "7/robot1/cmd_vel/geometry_msgs::msg::dds_::Twist_/TypeHashNotSupported"
    assert names.rmw_subscription_key(0, "/odom", cdr.ODOMETRY) == "0/odom/nav_msgs::msg::dds_::Odometry_/*"
    assert names.bridge_key(names.fully_qualified("/tf", "/robot1")) == "tf"
    assert names.bridge_key(topic) == "robot1/cmd_vel"
    assert names.fully_qualified("camera/color/image_raw/", "robot1/") == "/robot1/camera/color/image_raw"
    for bad in ("", "/", "cmd vel", "cmd_*"):
        with pytest.raises(names.WireError):
            names.fully_qualified(bad)


@pytest.mark.parametrize("msgtype", sorted(DOC_HASHES))
def test_type_hashes_match_the_documented_table(msgtype):
    assert cdr.hash_segment(msgtype, "jazzy") == DOC_HASHES[msgtype]
    assert cdr.hash_segment(msgtype, "humble") == "TypeHashNotSupported"


# --- attachment -----------------------------------------------------------------------------------
def test_attachment_is_the_33_bytes_of_zenoh_ext_serializer():
    gid = bytes(range(0xA0, 0xB0))
    attachment = names.Attachment(1, STAMP_NS, gid)
    expected = struct.pack("<q", 1) + struct.pack("<q", STAMP_NS) + b"\x10" + gid
    assert attachment.encode() == expected
    assert len(expected) == names.ATTACHMENT_BYTES == 33
    serialized = zenoh.ext.z_serialize((zenoh.ext.Int64(1), zenoh.ext.Int64(STAMP_NS), gid)).to_bytes()
    assert serialized == expected
    assert names.Attachment.decode(expected) == attachment


@pytest.mark.parametrize("bad", [None, b"", b"\x00" * 32, b"\x00" * 34,
                                 struct.pack("<qqB", 1, 2, 15) + b"\x00" * 16,
                                 struct.pack("<qqB", -1, 2, 16) + b"\x00" * 16])
def test_malformed_attachments_are_refused(bad):
    with pytest.raises(names.WireError):
        names.Attachment.decode(bad)


def test_gid_is_stable_and_16_bytes():
    assert names.gid_of("a") == names.gid_of("a") != names.gid_of("b")
    assert len(names.gid_of("a")) == 16


# --- liveliness tokens ----------------------------------------------------------------------------
def test_liveliness_tokens_follow_the_documented_grammar():
    node = names.NodeIdentity(zid=ZID, domain_id=0, node_name="humanfollow_bridge")
    assert node.node_token() == f"@ros2_lv/0/{ZID}/0/0/NN/%/%/humanfollow_bridge"
    publisher = node.entity_token(10, "MP", "/cmd_vel", cdr.TWIST, TWIST_HASH, depth=10)
    assert publisher == (f"@ros2_lv/0/{ZID}/0/10/MP/%/%/humanfollow_bridge/%cmd_vel/"
                         f"geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}/::,10:,:,:,,")


def test_tokens_with_namespace_subscription_and_qos():
    node = names.NodeIdentity(zid=ZID, domain_id=3, node_name="humanfollow_bridge", namespace="/robot1")
    assert node.node_token() == f"@ros2_lv/3/{ZID}/0/0/NN/%/%robot1/humanfollow_bridge"
    token = node.entity_token(4, "MS", "/robot1/camera/color/image_raw", cdr.IMAGE, "TypeHashNotSupported",
                              depth=5, reliability="best_effort")
    assert token == (f"@ros2_lv/3/{ZID}/0/4/MS/%/%robot1/humanfollow_bridge/%robot1%camera%color%image_raw/"
                     "sensor_msgs::msg::dds_::Image_/TypeHashNotSupported/2::,5:,:,:,,")
    assert names.qos_segment(42) == "::,:,:,:,,"  # rmw_zenoh's default profile: every field empty
    with pytest.raises(names.WireError):
        node.entity_token(1, "NN", "/x", cdr.TWIST, TWIST_HASH, depth=10)


# --- CDR out --------------------------------------------------------------------------------------
def command(linear: float, angular: float) -> VelocityCommand:
    return VelocityCommand(stamp_ns=5, seq=1, linear=linear, angular=angular, reason="following")


def test_twist_bytes():
    msgtype, msg = mapping.twist(command(0.5, -0.25), stamped=False, frame_id="base_link", stamp_ns=STAMP_NS)
    payload = cdr.serialize(msg, msgtype)
    assert msgtype == cdr.TWIST
    assert payload == HEADER + struct.pack("<6d", 0.5, 0.0, 0.0, 0.0, 0.0, -0.25)
    assert len(payload) == 52
    back = cdr.deserialize(payload, cdr.TWIST)
    assert (back.linear.x, back.angular.z) == (0.5, -0.25)


def test_twist_stamped_bytes_carry_the_send_time():
    msgtype, msg = mapping.twist(command(0.3, 0.1), stamped=True, frame_id="base_link", stamp_ns=STAMP_NS)
    payload = cdr.serialize(msg, msgtype)
    body = pad(ros_header(STAMP_NS, "base_link"), 8) + struct.pack("<6d", 0.3, 0.0, 0.0, 0.0, 0.0, 0.1)
    assert msgtype == cdr.TWIST_STAMPED
    assert payload == HEADER + body
    assert len(payload) == 76
    back = cdr.deserialize(payload, cdr.TWIST_STAMPED)
    assert mapping.ns_of(back.header.stamp) == STAMP_NS and back.header.frame_id == "base_link"


def target(x: float, y: float) -> TargetPose:
    return TargetPose(stamp_ns=STAMP_NS, seq=3, frame_seq=9, robot_x=x, robot_y=y, map_x=0.0, map_y=0.0, pl=0)


def test_pose_stamped_bytes():
    payload = cdr.serialize(mapping.pose_stamped(target(2.0, 1.0), frame_id="base_link"), cdr.POSE_STAMPED)
    half = math.atan2(1.0, 2.0) / 2
    body = pad(ros_header(STAMP_NS, "base_link"), 8) + struct.pack(
        "<7d", 2.0, 1.0, 0.0, 0.0, 0.0, math.sin(half), math.cos(half))
    assert payload == HEADER + body
    assert len(payload) == 84


def test_tf_message_bytes():
    msg = mapping.target_transform(target(2.0, -1.0), parent="base_link", child="target")
    payload = cdr.serialize(msg, cdr.TF_MESSAGE)
    half = math.atan2(-1.0, 2.0) / 2
    body = pad(struct.pack("<I", 1) + ros_header(STAMP_NS, "base_link"), 4) + cdr_string("target")
    body = pad(body, 8) + struct.pack("<7d", 2.0, -1.0, 0.0, 0.0, 0.0, math.sin(half), math.cos(half))
    assert payload == HEADER + body
    back = cdr.deserialize(payload, cdr.TF_MESSAGE)
    assert back.transforms[0].child_frame_id == "target"


def test_diagnostics_bytes():
    from shared.schemas import Health
    health = Health(stamp_ns=STAMP_NS, seq=1, service="tracker", state="degraded", frames_in=3, frames_out=2,
                    dropped=1, rejected=0, detail="slow")
    payload = cdr.serialize(mapping.diagnostics(health, hardware_id="robot1"), cdr.DIAGNOSTIC_ARRAY)
    body = ros_header(STAMP_NS, "")
    body = pad(body, 4) + struct.pack("<I", 1) + struct.pack("<b", 1)   # one status, level WARN
    body = pad(body, 4) + cdr_string("humanfollow/tracker")
    body = pad(body, 4) + cdr_string("degraded: slow")
    body = pad(body, 4) + cdr_string("robot1")
    body = pad(body, 4) + struct.pack("<I", 4)
    for key, value in (("frames_in", "3"), ("frames_out", "2"), ("dropped", "1"), ("rejected", "0")):
        body = pad(body, 4) + cdr_string(key)
        body = pad(body, 4) + cdr_string(value)
    assert payload == HEADER + body


# --- CDR in ---------------------------------------------------------------------------------------
def covariance() -> list[float]:
    return [float(i) for i in range(36)]


def odometry_bytes(x: float, y: float, yaw: float) -> bytes:
    body = pad(ros_header(STAMP_NS, "odom"), 4) + cdr_string("base_link")
    body = pad(body, 8) + struct.pack("<7d", x, y, 0.0, 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    body += struct.pack("<36d", *covariance()) + struct.pack("<6d", 0.2, 0, 0, 0, 0, 0.1)
    body += struct.pack("<36d", *([0.0] * 36))
    return HEADER + body


def test_odometry_bytes_to_robot_pose():
    payload = odometry_bytes(1.5, -2.0, 0.7)
    assert len(payload) == 4 + 40 + 56 + 288 + 48 + 288  # header+child frame padded to 8: 40
    pose = mapping.odometry_to_pose(cdr.deserialize(payload, cdr.ODOMETRY), seq=4, default_frame="odom")
    assert (pose.stamp_ns, pose.frame_id, pose.source) == (STAMP_NS, "odom", "odometry")
    assert (pose.x, pose.y) == (1.5, -2.0) and pose.yaw == pytest.approx(0.7)
    assert pose.covariance == (0.0, 1.0, 5.0, 6.0, 7.0, 11.0, 30.0, 31.0, 35.0)


def test_pose_with_covariance_bytes_to_robot_pose():
    body = pad(ros_header(STAMP_NS, "map"), 8) + struct.pack(
        "<7d", 3.0, 4.0, 0.0, 0.0, 0.0, math.sin(-1.0), math.cos(-1.0)) + struct.pack("<36d", *covariance())
    pose = mapping.slam_to_pose(cdr.deserialize(HEADER + body, cdr.POSE_COV_STAMPED), seq=1, default_frame="map")
    assert (pose.x, pose.y, pose.frame_id, pose.source) == (3.0, 4.0, "map", "slam")
    assert pose.yaw == pytest.approx(-2.0)


def image_bytes(stamp_ns: int, encoding: str, pixels: np.ndarray) -> bytes:
    height, width = pixels.shape[:2]
    data = np.ascontiguousarray(pixels).tobytes()
    step = len(data) // height
    body = ros_header(stamp_ns, "camera") + b""
    body = pad(body, 4) + struct.pack("<II", height, width) + cdr_string(encoding)
    body += struct.pack("<B", 0)
    body = pad(body, 4) + struct.pack("<I", step) + struct.pack("<I", len(data)) + data
    return HEADER + body


def test_image_bytes_to_rgbd_frame():
    from services.ros2.frames import intrinsics_of
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    depth = np.array([[1000, 2000, 0], [65535, 1, 2]], dtype="<u2")
    colour = cdr.deserialize(image_bytes(STAMP_NS, "bgr8", rgb), cdr.IMAGE)
    depth_msg = cdr.deserialize(image_bytes(STAMP_NS, "16UC1", depth), cdr.IMAGE)
    info = cdr.types()[cdr.CAMERA_INFO](
        header=mapping.header(STAMP_NS, "camera"), height=2, width=3, distortion_model="plumb_bob",
        d=np.zeros(5), k=np.array([10.0, 0, 1.5, 0, 11.0, 1.0, 0, 0, 1]), r=np.eye(3).ravel(), p=np.zeros(12),
        binning_x=0, binning_y=0, roi=cdr.types()["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))
    info = cdr.deserialize(cdr.serialize(info, cdr.CAMERA_INFO), cdr.CAMERA_INFO)
    assert intrinsics_of(info).fx == 10.0
    assembler = FrameAssembler(pair_tolerance_s=0.02, max_age_s=1e12, frame_id="camera", with_depth=True,
                               compressed=False, clock_ns=lambda: STAMP_NS)
    assembler.on_camera_info(info)
    assert assembler.on_colour(colour) is None
    frame = assembler.on_depth(depth_msg)
    assert frame is not None and frame.stamp_ns == STAMP_NS
    np.testing.assert_array_equal(frame.rgb, rgb[:, :, ::-1])
    np.testing.assert_array_equal(frame.depth, depth)
    assert (frame.intrinsics.fx, frame.intrinsics.fy, frame.intrinsics.cx, frame.intrinsics.cy) == (10, 11, 1.5, 1)


def test_humble_serialises_the_same_bytes():
    _, msg = mapping.twist(command(0.5, -0.25), stamped=False, frame_id="base_link", stamp_ns=STAMP_NS,
                           distro="humble")
    assert cdr.serialize(msg, cdr.TWIST, "humble") == HEADER + struct.pack("<6d", 0.5, 0.0, 0.0, 0.0, 0.0, -0.25)


def test_compressed_colour_and_32fc1_depth_bytes():
    import cv2
    rgb = np.zeros((4, 6, 3), np.uint8)
    rgb[:, :3] = (200, 30, 10)
    ok, png = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    assert ok
    body = pad(ros_header(STAMP_NS, "camera"), 4) + cdr_string("png")
    body = pad(body, 4) + struct.pack("<I", png.size) + png.tobytes()
    compressed = cdr.deserialize(HEADER + body, cdr.COMPRESSED_IMAGE)
    metres = np.full((4, 6), 1.25, "<f4")
    metres[0, 0] = np.nan
    depth_msg = cdr.deserialize(image_bytes(STAMP_NS, "32FC1", metres), cdr.IMAGE)
    assembler = FrameAssembler(pair_tolerance_s=0.02, max_age_s=1e12, frame_id="camera", with_depth=True,
                               compressed=True, clock_ns=lambda: STAMP_NS)
    info = cdr.types()[cdr.CAMERA_INFO](
        header=mapping.header(STAMP_NS, "camera"), height=4, width=6, distortion_model="plumb_bob",
        d=np.zeros(5), k=np.array([5.0, 0, 3, 0, 5.0, 2, 0, 0, 1]), r=np.eye(3).ravel(), p=np.zeros(12),
        binning_x=0, binning_y=0, roi=cdr.types()["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))
    assembler.on_camera_info(info)
    assembler.on_colour(compressed)
    frame = assembler.on_depth(depth_msg)
    np.testing.assert_array_equal(frame.rgb, rgb)
    assert int(frame.depth[0, 0]) == 0 and int(frame.depth[1, 1]) == 1250
