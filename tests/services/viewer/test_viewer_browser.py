"""The live page in a real browser (Debian's headless Chromium) on a simulated run over real Zenoh.

The launcher's sim profile runs (router, sim, tracker, re-id, motion, pose, monitor, viewer) on
free ports; the test watches the tracks on the bus itself and checks what the page shows: a real
camera frame (its pixels change), the PL of the latest TargetTrack, a killed service in red
within 2 s, and the page reconnecting by itself after the viewer is killed and restarted.
``HF_UPDATE_SCREENSHOTS=1`` also writes the two screenshots of docs/.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import tempfile
import threading
import time

import cv2
import numpy as np
import pytest

from shared.bus import ZenohBus
from shared.schemas import TargetTrack
from shared.settings import BusSettings
from tests.procs import ROOT, ServiceProcess

pytestmark = pytest.mark.integration
CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
DOCS = ROOT / "docs"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def browser():
    if not (CHROMIUM and DRIVER):
        pytest.skip("Debian's chromium and chromium-driver are not installed (apt-get install chromium "
                    "chromium-driver; .ci/run installs them)")
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="hf-chromium-")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-dev-shm-usage",
                 f"--user-data-dir={profile}", "--window-size=1400,1050"):
        options.add_argument(flag)
    driver = webdriver.Chrome(options=options, service=Service(DRIVER))
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def _page(driver, script: str):  # type: ignore[no-untyped-def]
    return driver.execute_script(script)


def _wait(predicate, timeout: float, step: float = 0.05):  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(step)
    return None


def _camera_pixels(driver) -> np.ndarray:  # type: ignore[no-untyped-def]
    png = driver.find_element("id", "camera").screenshot_as_png
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)


def _status(driver, service: str) -> str | None:  # type: ignore[no-untyped-def]
    return _page(driver, f"const r = document.querySelector('#services tr[data-service=\"{service}\"]');"
                         "return r ? r.dataset.status : null;")


def _pid(launcher: ServiceProcess, service: str) -> int:
    pids = re.findall(rf"started {service} \(pid (\d+)\)", launcher.output())
    assert pids, launcher.output()
    return int(pids[-1])


def test_live_page_shows_frames_pl_and_health_and_reconnects(browser, tmp_path) -> None:
    port, http_port, ws_port = _free_port(), _free_port(), _free_port()
    robot = f"view{port}"
    launcher = ServiceProcess(
        "deploy.launcher", "up", "sim", "--port", str(port), "--robot-id", robot, "--skip", "recorder",
        "--grace", "3", "--set", "sim.scenario=distractor", "--set", f"reid.gallery={tmp_path / 'gallery.npz'}",
        "--set", f"viewer.http-port={http_port}", "--set", f"viewer.ws-port={ws_port}")
    tracks: list[TargetTrack] = []
    lock = threading.Lock()

    def keep(track: TargetTrack) -> None:
        with lock:
            tracks.append(track)

    try:
        launcher.wait_for(r"\[viewer\].*viewer: page http", 60)
        with ZenohBus(BusSettings(robot_id=robot, mode="client", connect=(f"tcp/127.0.0.1:{port}",))) as bus, \
                bus.subscribe(bus.keys.tracks, keep):
            url = f"http://127.0.0.1:{http_port}/"
            browser.get(url)
            shown = _wait(lambda: _page(browser, "return document.getElementById('track-seq').textContent") != "–",
                          90, 0.2)
            assert shown, f"the page never showed a track\n{launcher.output()[-4000:]}"
            time.sleep(2.0)  # the indicator curves fill in

            first = _camera_pixels(browser)
            time.sleep(1.0)
            second = _camera_pixels(browser)
            assert first.std() > 10, "the camera canvas is blank"
            assert np.abs(first.astype(int) - second.astype(int)).mean() > 0.5, "the camera image did not change"

            for _ in range(3):  # what the page shows is the bus's latest TargetTrack, seconds old at most
                seq, pl = _page(browser, "return [document.getElementById('track-seq').textContent,"
                                         " document.getElementById('pl').textContent]")
                with lock:
                    by_seq = {t.seq: t for t in tracks}
                    latest = tracks[-1].seq
                assert int(seq) in by_seq and by_seq[int(seq)].pl == int(pl), (seq, pl)
                assert latest - int(seq) <= 15, f"the page shows track {seq}, the bus is at {latest}"
                time.sleep(0.3)
            if os.environ.get("HF_UPDATE_SCREENSHOTS"):  # a picture with some history on the curves
                def shown_seq() -> int:
                    text = _page(browser, "return document.getElementById('track-seq').textContent")
                    return int(text) if text.isdigit() else -1

                _wait(lambda: shown_seq() >= 150, 90, 0.5)
                browser.save_screenshot(str(DOCS / "viewer-live.png"))

            assert _status(browser, "pose") == "ok"
            os.kill(_pid(launcher, "pose"), signal.SIGKILL)
            killed = time.monotonic()
            assert _wait(lambda: _status(browser, "pose") == "down", 2.0), "the killed service did not turn red"
            red_after = time.monotonic() - killed
            if os.environ.get("HF_UPDATE_SCREENSHOTS"):
                browser.save_screenshot(str(DOCS / "viewer-service-down.png"))
            assert red_after < 2.0
            assert _wait(lambda: _status(browser, "pose") == "ok", 30, 0.2), "the restarted service stayed red"

            os.kill(_pid(launcher, "viewer"), signal.SIGKILL)  # the launcher restarts it
            assert _wait(lambda: "reconnecting" in _page(browser, "return document.getElementById('conn')"
                                                                  ".textContent"), 3.0)
            assert _wait(lambda: _page(browser, "return document.getElementById('conn').textContent") == "live",
                         40, 0.2), "the page did not reconnect to the restarted viewer"
    finally:
        launcher.terminate(timeout=20.0)


def test_the_page_redraws_at_10_hz_or_more(browser) -> None:
    """The in-process viewer fed 30 frames/s with a track each: the page draws >= 10 new states and
    camera frames a second (best 2 s window of five, so a moment of load elsewhere does not decide)."""
    from services.viewer.service import ViewerSettings, run_viewer
    from shared.membus import MemoryBus
    from shared.runtime import Counters

    from .conftest import publish, scripted_run

    bus = MemoryBus()
    stopping = threading.Event()
    ports: list[tuple[int, int | None]] = []
    viewer = threading.Thread(target=run_viewer, daemon=True,
                              args=(bus, ViewerSettings(http_port=0, foxglove=False), stopping, Counters(),
                                    lambda *p: ports.append(p)))
    viewer.start()
    assert _wait(lambda: ports, 10)
    messages = scripted_run(bus, 1.0)
    frames = [i for i, (_, m) in enumerate(messages) if m.type == "rgbd_frame"]

    def feed() -> None:
        while not stopping.is_set():
            for start, end in zip(frames, frames[1:] + [len(messages)]):
                if stopping.is_set():
                    return
                publish(bus, messages[start:end])
                time.sleep(1 / 30)

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    try:
        browser.get(f"http://127.0.0.1:{ports[0][0]}/")
        assert _wait(lambda: _page(browser, "return window.hfStats.frames") > 0, 20)
        best = (0.0, 0.0)
        for _ in range(5):
            before = _page(browser, "return Object.assign({}, window.hfStats)")
            start = time.monotonic()
            time.sleep(2.0)
            after = _page(browser, "return Object.assign({}, window.hfStats)")
            seconds = time.monotonic() - start
            rates = ((after["states"] - before["states"]) / seconds, (after["frames"] - before["frames"]) / seconds)
            best = max(best, rates)
        print(f"page: {best[0]:.1f} states/s, {best[1]:.1f} camera frames/s (load {os.getloadavg()[0]:.1f})")
        assert best[0] >= 10 and best[1] >= 10, f"states {best[0]:.1f}/s, camera frames {best[1]:.1f}/s"
    finally:
        stopping.set()
        feeder.join(10)
        viewer.join(10)
        bus.close()
