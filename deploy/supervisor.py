"""Run a set of OS processes: interleaved prefixed logs, restarts with back-off, orderly stop.

Each child runs in its own process group with stdout and stderr merged into one pipe; a reader
thread per child copies its lines to the launcher's output as ``[name] line``. The launcher's own
messages go through the same ``Output`` (``[launcher] ...``), so lines never tear.

A child that exits is restarted according to its policy after a back-off that doubles per
consecutive failure; a run longer than ``stable_after_s`` resets the count. After
``max_failures`` failures in a row the supervisor gives up and stops everything (exit code 1).

A process can also hang without exiting (SIGSTOP, a deadlock, a router that no longer routes):
with a ``shared.watchdog.Watchdog`` fed with the services' ``Health``, a process it judges
silent or stalled is SIGKILLed and restarted at once (the hang already cost its time; the
failure still counts towards ``max_failures``).
Stopping sends SIGTERM to every process group (services first, in reverse start order, the
router last), waits ``grace_s``, then SIGKILLs what is left.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import IO

from deploy.profiles import ProcessSpec, RestartPolicy
from shared.watchdog import Watchdog

LOG = logging.getLogger("launcher")


_PR_SET_PDEATHSIG = 1
STARVED_AFTER_S = 0.5
"""A supervision step this much later than due (0.1 s) means the machine starved us, and every
service's Health was late as well: the watchdog then judges nothing for a moment."""


def _die_with_parent() -> None:
    """In the child, before exec: get SIGTERM if the launcher dies, even by SIGKILL (Linux).

    Each child has its own process group (so Ctrl-C reaches only the launcher, which then stops
    them in order); without this a killed launcher would leave orphans running.
    """
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


class Output:
    """Line-atomic writer shared by the children's reader threads and the launcher's log."""

    def __init__(self, stream: IO[str] | None = None, width: int = 8) -> None:
        self._stream = stream if stream is not None else sys.stdout
        self._lock = threading.Lock()
        self.width = width

    def line(self, name: str, text: str) -> None:
        prefix = f"[{name}]".ljust(self.width + 2)
        with self._lock:
            self._stream.write(f"{prefix} {text}\n")
            self._stream.flush()


class OutputHandler(logging.Handler):
    """Logging handler that writes ``[launcher] message`` through an ``Output``."""

    def __init__(self, output: Output, name: str = "launcher") -> None:
        super().__init__()
        self._output = output
        self._name = name

    def emit(self, record: logging.LogRecord) -> None:
        self._output.line(self._name, self.format(record))


def describe_exit(code: int) -> str:
    if code < 0:
        return f"was killed by {signal.Signals(-code).name}"
    return f"exited with code {code}"


def wait_for_port(host: str, port: int, timeout_s: float, alive: Child | None = None) -> bool:
    """True once ``host:port`` accepts a TCP connection; False on timeout or if ``alive`` dies."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if alive is not None and not alive.running:
            return False
        try:
            with socket.create_connection((host, port), timeout=0.2):
                return True
        except OSError:
            time.sleep(0.05)
    return False


@dataclass
class Child:
    """One supervised process and its restart bookkeeping."""

    spec: ProcessSpec
    process: subprocess.Popen[bytes] | None = None
    reader: threading.Thread | None = None
    started_at: float = 0.0
    failures: int = 0
    restart_at: float | None = None
    finished: bool = False  # exited and will not be restarted
    hung: bool = False  # SIGKILLed by the watchdog: restart without back-off
    history: list[int] = field(default_factory=list)  # pids, oldest first

    @property
    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None


class Supervisor:
    def __init__(self, specs: Sequence[ProcessSpec], policy: RestartPolicy, output: Output, *,
                 grace_s: float = 5.0, base_env: dict[str, str] | None = None,
                 watchdog: Watchdog | None = None) -> None:
        self.children = [Child(spec) for spec in specs]
        self.watchdog = watchdog
        self._last_watch_s: float | None = None
        self.policy = policy
        self.output = output
        self.grace_s = grace_s
        self._base_env = dict(os.environ if base_env is None else base_env)
        self.output.width = max([output.width, *(len(spec.name) for spec in specs)])

    # --- starting ------------------------------------------------------------------------------
    def start(self, child: Child) -> bool:
        env = {**self._base_env, "PYTHONUNBUFFERED": "1", **child.spec.env}
        try:
            process = subprocess.Popen(
                child.spec.argv, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT, process_group=0, preexec_fn=_die_with_parent)
        except OSError as error:
            LOG.error("cannot start %s (%s): %s", child.spec.name, " ".join(child.spec.argv), error)
            return False
        child.process, child.started_at, child.restart_at = process, time.monotonic(), None
        child.history.append(process.pid)
        if self.watchdog is not None:
            self.watchdog.started(child.spec.name, child.started_at)
        child.reader = threading.Thread(target=self._pump, args=(child.spec.name, process),
                                        name=f"log-{child.spec.name}", daemon=True)
        child.reader.start()
        LOG.info("started %s (pid %d): %s", child.spec.name, process.pid, " ".join(child.spec.argv[1:]))
        return True

    def _pump(self, name: str, process: subprocess.Popen[bytes]) -> None:
        assert process.stdout is not None
        with process.stdout:
            for raw in process.stdout:
                self.output.line(name, raw.decode("utf-8", errors="replace").rstrip("\r\n"))

    # --- watching ------------------------------------------------------------------------------
    def _on_exit(self, child: Child, code: int, now: float) -> str | None:
        """Decide what an exit means; returns 'done' or 'failed' when the launch must end."""
        name, spec = child.spec.name, child.spec
        ran_s = now - child.started_at
        if child.reader is not None:
            child.reader.join(timeout=1.0)  # print its last lines before ours
        if code == 0 and spec.ends_launch:
            LOG.info("%s finished (code 0 after %.1f s): ending the launch", name, ran_s)
            child.finished = True
            return "done"
        if code == 0 and spec.restart != "always":
            LOG.info("%s finished (code 0 after %.1f s); not restarted", name, ran_s)
            child.finished = True
            return None
        if spec.restart == "never":
            LOG.error("%s %s after %.1f s; restart policy is never", name, describe_exit(code), ran_s)
            child.finished = True
            return "failed"
        if ran_s >= self.policy.stable_after_s:
            child.failures = 0
        child.failures += 1
        if child.failures >= self.policy.max_failures:
            LOG.error("%s %s after %.1f s: %d failures in a row, giving up", name,
                      describe_exit(code), ran_s, child.failures)
            child.finished = True
            return "failed"
        backoff = 0.0 if child.hung else min(self.policy.max_backoff_s,
                                             self.policy.initial_backoff_s * 2 ** (child.failures - 1))
        child.hung = False
        child.restart_at = now + backoff
        LOG.warning("%s %s after %.1f s; restarting in %.1f s (failure %d of %d)", name,
                    describe_exit(code), ran_s, backoff, child.failures, self.policy.max_failures)
        return None

    def step(self) -> str | None:
        """Reap exits and run due restarts once; 'done' or 'failed' ends the launch."""
        now = time.monotonic()
        for child in self.children:
            if child.finished:
                continue
            if child.process is not None and child.restart_at is None:
                code = child.process.poll()
                if code is not None:
                    outcome = self._on_exit(child, code, now)
                    if outcome is not None:
                        return outcome
            if child.restart_at is not None and now >= child.restart_at:
                started = self.start(child)
                if not started:
                    child.restart_at = now + self.policy.max_backoff_s
        self._kill_hung(now)
        return None

    def _kill_hung(self, now: float) -> None:
        """SIGKILL what the watchdog judges hung; the next ``step`` reaps and restarts it."""
        if self.watchdog is None:
            return
        gap, self._last_watch_s = now - (self._last_watch_s or now), now
        if gap > STARVED_AFTER_S:  # we were not scheduled: nobody's Health could be judged fairly
            LOG.warning("the launcher was not scheduled for %.1f s: judging no hang for %.1f s", gap,
                        self.watchdog.settings.health_timeout_s)
            self.watchdog.pause(now, self.watchdog.settings.health_timeout_s)
            return
        running = {child.spec.name: child for child in self.children
                   if child.running and child.restart_at is None and not child.finished}
        for name, why in self.watchdog.hung(now, running):
            child = running.get(name)
            if child is None:
                continue
            LOG.warning("%s hangs (%s): SIGKILL and restart", name, why)
            child.hung = True
            self._signal(child, signal.SIGKILL)

    def run(self, stop: threading.Event, poll_s: float = 0.1) -> int:
        """Supervise until ``stop`` is set (exit 0), a launch-ending exit (0) or a give-up (1)."""
        outcome: str | None = None
        while outcome is None and not stop.wait(poll_s):
            outcome = self.step()
        if outcome is None:
            LOG.info("stop requested")
        self.stop_all()
        return 1 if outcome == "failed" else 0

    # --- stopping ------------------------------------------------------------------------------
    def stop_all(self) -> None:
        """SIGTERM every process group, wait, SIGKILL the rest: the services together (in reverse
        start order), then the first process, the router they talk through."""
        for group in (self.children[1:][::-1], self.children[:1]):
            running = [child for child in group if child.running]
            for child in running:
                self._signal(child, signal.SIGTERM)
            deadline = time.monotonic() + self.grace_s
            for child in running:
                assert child.process is not None
                try:
                    child.process.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    LOG.warning("%s did not stop within %.1f s: SIGKILL", child.spec.name, self.grace_s)
                    self._signal(child, signal.SIGKILL)
                    child.process.wait()
        for child in self.children:
            if child.process is not None and child.process.returncode is not None and child.reader:
                child.reader.join(timeout=1.0)
            child.finished = True
        LOG.info("all processes stopped")

    @staticmethod
    def _signal(child: Child, signum: signal.Signals) -> None:
        assert child.process is not None
        with contextlib.suppress(ProcessLookupError):  # already gone between poll and kill
            os.killpg(child.process.pid, signum)
