"""A WebSocket client against the viewer's foxglove-sdk server: the channels, and a message of each."""

from __future__ import annotations

import base64
import json
import struct
import threading
import time

from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory
from websockets.sync.client import connect

from .conftest import publish, scripted_run

SUBPROTOCOL = "foxglove.sdk.v1"


def test_advertised_channels_each_deliver_decodable_messages(viewer) -> None:
    keys = viewer.bus.keys
    messages = scripted_run(viewer.bus, 0.4)
    stop = threading.Event()

    def keep_publishing() -> None:
        while not stop.is_set():
            publish(viewer.bus, messages)

    feeder = threading.Thread(target=keep_publishing, daemon=True)
    feeder.start()
    try:
        with connect(f"ws://127.0.0.1:{viewer.ws_port}", subprotocols=[SUBPROTOCOL], open_timeout=5) as ws:
            assert ws.subprotocol == SUBPROTOCOL
            expected = {
                keys.frames.key: "rgbd_frame", f"{keys.frames.key}/color": "foxglove.CompressedImage",
                f"{keys.frames.key}/depth": "foxglove.RawImage",
                f"{keys.frames.key}/calibration": "foxglove.CameraCalibration",
                keys.tracks.key: "target_track", f"{keys.tracks.key}/annotations": "foxglove.ImageAnnotations",
                keys.cmd_vel.key: "velocity_command", keys.slam_pose.key: "robot_pose",
                f"{keys.slam_pose.key}/pose": "foxglove.PoseInFrame", "/tf": "foxglove.FrameTransform",
                keys.target_pose.key: "target_pose", "/routes": "foxglove.SceneUpdate",
                keys.health("tracker").key: "health"}
            channels: dict[int, dict] = {}
            deadline = time.monotonic() + 15
            while time.monotonic() < deadline and not set(expected) <= {c["topic"] for c in channels.values()}:
                frame = ws.recv(timeout=5)
                if isinstance(frame, str):
                    op = json.loads(frame)
                    if op["op"] == "advertise":
                        channels.update({c["id"]: c for c in op["channels"]})
            by_topic = {c["topic"]: c for c in channels.values()}
            assert set(expected) <= set(by_topic), sorted(by_topic)
            for topic, schema_name in expected.items():
                assert by_topic[topic]["schemaName"] == schema_name, topic
                wanted = "json" if "." not in schema_name else "protobuf"
                assert by_topic[topic]["encoding"] == wanted, topic
            subscriptions = {n: by_topic[topic] for n, topic in enumerate(expected)}
            ws.send(json.dumps({"op": "subscribe",
                                "subscriptions": [{"id": n, "channelId": c["id"]} for n, c in subscriptions.items()]}))
            decoders = DecoderFactory()
            received: dict[int, object] = {}
            deadline = time.monotonic() + 20
            while len(received) < len(subscriptions) and time.monotonic() < deadline:
                frame = ws.recv(timeout=5)
                if isinstance(frame, str) or frame[0] != 0x01:
                    continue
                subscription, _log_time = struct.unpack_from("<IQ", frame, 1)
                payload = frame[13:]
                channel = subscriptions[subscription]
                if channel["encoding"] == "json":
                    received[subscription] = json.loads(payload)
                else:
                    schema = Schema(id=channel["id"], name=channel["schemaName"], encoding="protobuf",
                                    data=base64.b64decode(channel["schema"]))
                    received[subscription] = decoders.decoder_for("protobuf", schema)(payload)
            missing = [subscriptions[n]["topic"] for n in subscriptions if n not in received]
            assert not missing, f"no message on {missing}"
            track = received[list(expected).index(keys.tracks.key)]
            assert track["type"] == "target_track" and track["pl"] in (0, 1, 2)
            image = received[list(expected).index(f"{keys.frames.key}/color")]
            assert image.format == "jpeg" and image.data[:2] == b"\xff\xd8"
    finally:
        stop.set()
        feeder.join(10)
