"""The base side's deadman: the base stops by itself when motion's commands stop.

Motion publishes a command at a fixed rate, zeros included, so silence means that something on
the way failed: motion crashed or hangs, the router died, the network went. Whatever failed
cannot be trusted to send a last zero, so the component that hands commands to the base (the
simulator's base, the ROS 2 bridge) holds a ``Deadman``: it reports every command it applies
(``on_command``) and every change of motion's liveliness token (``on_liveliness``), and asks
``check`` before it drives the base. The deadman is *engaged* (the base must be at zero):

* until the first command arrives;
* once no command came for ``timeout_s`` (a hung motion, a stopped router);
* from the moment motion's liveliness token goes (a killed motion: no need to wait for the
  timeout) until the token is back and a new command arrives.

Pure: times are given by the caller (seconds on one monotonic clock); a lock makes the
liveliness callback, which runs on a transport thread, safe to call at any time.
"""

from __future__ import annotations

import threading

from pydantic import BaseModel, ConfigDict, Field

DEFAULT_TIMEOUT_S = 0.3


class DeadmanSettings(BaseModel):
    """How long the base trusts motion's last command."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    timeout_s: float = Field(
        default=DEFAULT_TIMEOUT_S, gt=0.0,
        description="no command from motion this long -> the base is stopped, s (motion sends >= 20 Hz)")


class Deadman:
    """Decides when the base must be held at zero; see the module docstring."""

    def __init__(self, settings: DeadmanSettings | None = None) -> None:
        self.settings = settings or DeadmanSettings()
        self._lock = threading.Lock()
        self._last_command_s: float | None = None
        self._motion_alive: bool | None = None  # None: no liveliness information (yet)
        self._engaged = True
        self._engaged_at_s = -float("inf")
        self._reason = "no command yet"
        self._reported = True  # the initial engagement is the normal state, not a trip
        self.trips = 0
        self.refused = 0

    @property
    def engaged(self) -> bool:
        """The base must be at zero now (as of the last ``check``, ``on_command`` or ``on_liveliness``)."""
        with self._lock:
            return self._engaged

    def on_command(self, now_s: float, arrived_s: float | None = None) -> bool:
        """A command from motion, received at ``arrived_s`` (default: ``now_s``), is about to be
        applied; False when it must not be: motion is gone, or it had arrived before the deadman
        engaged (it waited in a queue while the caller was blocked: stale)."""
        with self._lock:
            arrived_s = now_s if arrived_s is None else arrived_s
            if self._motion_alive is False or (self._engaged and arrived_s <= self._engaged_at_s):
                self.refused += 1
                return False
            self._last_command_s = arrived_s  # the silence counts from when it reached us
            self._engaged = False
            return True

    def on_liveliness(self, alive: bool, now_s: float) -> None:
        """Motion's liveliness token appeared (``alive``) or vanished."""
        with self._lock:
            self._motion_alive = alive
            if not alive and not self._engaged:
                self._engage("motion's liveliness token went", now_s)

    def check(self, now_s: float) -> str | None:
        """Engage on a silence longer than the timeout; returns why, once per engagement."""
        with self._lock:
            if not self._engaged and self._last_command_s is not None:
                silence = now_s - self._last_command_s
                if silence > self.settings.timeout_s:
                    self._engage(f"no command from motion for {silence:.2f} s "
                                 f"(limit {self.settings.timeout_s:.2f} s)", now_s)
            if self._reported:
                return None
            self._reported = True
            return self._reason

    def _engage(self, reason: str, now_s: float) -> None:
        self._engaged, self._engaged_at_s, self._reason, self._reported = True, now_s, reason, False
        self.trips += 1
