"""The viewer on the in-memory bus: the JSON and JPEG the page polls, health turning red, read-only."""

from __future__ import annotations

import json
import time
import urllib.error
import urllib.request

import cv2
import numpy as np
import pytest

from shared.schemas import Health

from .conftest import publish, scripted_run


def _get(url: str) -> tuple[int, bytes, dict[str, str]]:
    with urllib.request.urlopen(url, timeout=5) as response:
        return response.status, response.read(), dict(response.headers)


def test_state_frame_and_routes_follow_the_bus(viewer) -> None:
    messages = scripted_run(viewer.bus, 0.5)
    publish(viewer.bus, messages)
    status, body, _ = _get(viewer.url + "/state.json")
    state = json.loads(body)
    frames = [m for _, m in messages if m.type == "rgbd_frame"]
    tracks = [m for _, m in messages if m.type == "target_track"]
    assert state["frame"]["seq"] == frames[-1].seq
    assert state["track"]["pl"] == tracks[-1].pl and state["track"]["seq"] == tracks[-1].seq
    assert len(state["indicators"]) == len(tracks) and state["indicators"][-1][0] == 0.0
    assert state["command"]["reason"] == "following" and state["command"]["linear"] == 0.3
    assert [s["name"] for s in state["services"]] == ["tracker"] and state["services"][0]["status"] == "ok"
    status, jpeg, headers = _get(viewer.url + "/frame.jpg")
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert status == 200 and image.shape == frames[-1].rgb.shape and int(headers["X-Frame-Seq"]) == frames[-1].seq
    error = np.abs(cv2.cvtColor(image, cv2.COLOR_BGR2RGB).astype(int) - frames[-1].rgb).mean()
    assert error < 4.0  # the real frame, JPEG-compressed
    routes = json.loads(_get(viewer.url + "/routes.json")[1])
    assert len(routes["robot"]) >= 2 and len(routes["person"]) >= 2
    for page in ("/", "/viewer.js", "/viewer.css"):
        assert _get(viewer.url + page)[0] == 200


def test_a_service_that_goes_or_stops_reporting_turns_down(viewer) -> None:
    bus = viewer.bus
    token = bus.alive("pose")
    with bus.publisher(bus.keys.health("pose")) as publisher:
        publisher.put(Health(stamp_ns=1, seq=0, service="pose", state="running", frames_in=0, frames_out=0,
                             dropped=0, rejected=0))
        def status() -> str:
            return next(s for s in json.loads(_get(viewer.url + "/state.json")[1])["services"]
                        if s["name"] == "pose")["status"]

        assert status() == "ok"
        token.close()  # the process is gone: its liveliness token vanishes at once
        assert status() == "down"
        bus.alive("pose")  # back, and reporting again
        publisher.put(Health(stamp_ns=2, seq=1, service="pose", state="running", frames_in=0, frames_out=0,
                             dropped=0, rejected=0))
        assert status() == "ok"
        time.sleep(1.8)  # a hung process keeps its token but its health stops
        assert status() == "down"


def test_the_viewer_only_reads(viewer) -> None:
    seen: list[str] = []
    with viewer.bus.subscribe_raw(viewer.bus.keys.everything, lambda key, payload, kind: seen.append(key)):
        messages = scripted_run(viewer.bus, 0.2)
        publish(viewer.bus, messages)
        time.sleep(0.3)
    assert len(seen) == len(messages)  # nothing but what the test published
    request = urllib.request.Request(viewer.url + "/state.json", data=b"{}", method="POST")
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(request, timeout=5)
    assert refused.value.code == 501
