"""What watching costs: the viewer's CPU with no client, the page in a browser, a Foxglove client.

    python -m lab.viewer.cost --seconds 20

Starts the launcher's sim profile in real time (no recorder) on free ports, then measures the
viewer process's CPU time (user + system, /proc) over ``--seconds`` in three phases: no client;
the page open in headless Chromium (also how often it drew a new state and a new camera frame);
a WebSocket client subscribed to every channel of the foxglove-sdk server (messages received).
Everything listens on 127.0.0.1 only.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import socket
import tempfile
import threading
import time
from pathlib import Path

from tests.procs import ServiceProcess

TICKS = os.sysconf("SC_CLK_TCK")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS  # utime, stime


def measure(pid: int, seconds: float) -> float:
    """CPU share of one core (1.0 = a whole core) over ``seconds``."""
    start, wall = cpu_seconds(pid), time.monotonic()
    time.sleep(seconds)
    return (cpu_seconds(pid) - start) / (time.monotonic() - wall)


def chromium(profile: str):  # type: ignore[no-untyped-def]
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium") or "chromium"
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-dev-shm-usage",
                 f"--user-data-dir={profile}", "--window-size=1400,1050"):
        options.add_argument(flag)
    return webdriver.Chrome(options=options, service=Service(shutil.which("chromedriver") or "chromedriver"))


def foxglove_client(port: int, stop: threading.Event, counts: dict[str, int]) -> None:
    from websockets.sync.client import connect
    from websockets.typing import Subprotocol

    with connect(f"ws://127.0.0.1:{port}", subprotocols=[Subprotocol("foxglove.sdk.v1")], open_timeout=5) as ws:
        subscribed: set[int] = set()
        while not stop.is_set():
            try:
                frame = ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            if isinstance(frame, str):
                op = json.loads(frame)
                if op.get("op") == "advertise":
                    new = [c["id"] for c in op["channels"] if c["id"] not in subscribed]
                    subscribed.update(new)
                    ws.send(json.dumps({"op": "subscribe",
                                        "subscriptions": [{"id": c, "channelId": c} for c in new]}))
            else:
                counts["messages"] += 1
                counts["bytes"] += len(frame)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.viewer.cost", description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--scenario", default="indoor_route")
    args = parser.parse_args(argv)
    port, http_port, ws_port = _free_port(), _free_port(), _free_port()
    folder = tempfile.mkdtemp(prefix="hf-viewer-cost-")
    launcher = ServiceProcess(
        "deploy.launcher", "up", "sim", "--port", str(port), "--robot-id", f"cost{port}", "--skip", "recorder",
        "--grace", "3", "--set", f"sim.scenario={args.scenario}", "--set", f"reid.gallery={folder}/gallery.npz",
        "--set", f"viewer.http-port={http_port}", "--set", f"viewer.ws-port={ws_port}")
    try:
        launcher.wait_for(r"\[viewer\].*viewer: page http", 60)
        launcher.wait_for(r"started sim", 90)
        time.sleep(3.0)
        pid = int(re.findall(r"started viewer \(pid (\d+)\)", launcher.output())[-1])
        idle = measure(pid, args.seconds)
        print(f"no client:        viewer CPU {idle:.1%} of one core")
        driver = chromium(f"{folder}/chromium")
        try:
            driver.get(f"http://127.0.0.1:{http_port}/")
            time.sleep(2.0)
            before = driver.execute_script("return Object.assign({}, window.hfStats)")
            page = measure(pid, args.seconds)
            after = driver.execute_script("return Object.assign({}, window.hfStats)")
            states = (after["states"] - before["states"]) / args.seconds
            frames = (after["frames"] - before["frames"]) / args.seconds
            print(f"page in Chromium: viewer CPU {page:.1%} of one core; the page drew {states:.1f} states/s "
                  f"and {frames:.1f} camera frames/s")
        finally:
            driver.quit()
        stop, counts = threading.Event(), {"messages": 0, "bytes": 0}
        client = threading.Thread(target=foxglove_client, args=(ws_port, stop, counts), daemon=True)
        client.start()
        time.sleep(2.0)
        start_counts = dict(counts)
        fox = measure(pid, args.seconds)
        rate = (counts["messages"] - start_counts["messages"]) / args.seconds
        volume = (counts["bytes"] - start_counts["bytes"]) / args.seconds / 1e6
        stop.set()
        client.join(5)
        print(f"Foxglove client:  viewer CPU {fox:.1%} of one core; {rate:.0f} messages/s, {volume:.2f} MB/s "
              "(every channel subscribed)")
        print(f"load average during the run: {os.getloadavg()[0]:.1f} (2 cores)")
    finally:
        launcher.terminate(timeout=20.0)
        shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
