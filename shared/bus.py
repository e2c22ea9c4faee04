"""The Zenoh bus: typed publish/subscribe, queryables, liveliness, over one session.

    with ZenohBus(settings) as bus:
        with bus.latest(bus.keys.frames) as frames, bus.publisher(bus.keys.tracks) as out:
            frame = frames.get(timeout=0.1)
            ...

``shared.membus.MemoryBus`` has the same interface without a network, for unit tests.
The session is configured explicitly: mode, listen and connect endpoints, multicast scouting off
unless asked, and an optional json5 file applied first so TLS, authentication and ACL need no code.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable
from typing import Any, Generic, TypeVar

import zenoh

from shared.arrays import carries_arrays
from shared.codec import DecodeError, decode, encode, encode_parts
from shared.delivery import Closer, RejectLog, Subscriptions, TypedPublisher, guarded
from shared.endpoints import EXPOSURE_HINT, LOOPBACK_LISTEN, exposure_problems
from shared.keys import Keys, Service, Topic
from shared.schemas import Message
from shared.settings import BusSettings
from shared.shmpool import SHM_POOL_BYTES, ShmPayloads, shm_enabled

log = logging.getLogger("humanfollow.bus")

M = TypeVar("M", bound=Message)
Q = TypeVar("Q", bound=Message)
R = TypeVar("R", bound=Message)


class BusError(RuntimeError):
    """A request got no valid reply, or the session could not be opened."""


RECONNECT_RETRY = {"period_init_ms": 200, "period_max_ms": 500, "period_increase_factor": 1.5}
"""How often a session tries to reach its router again after losing it: Zenoh's default backs
off to 4 s, so a restarted router would wait that long for its services. Applied unless the
json5 file sets ``connect/retry`` itself."""


class ExposedError(BusError):
    """The session would listen beyond loopback without TLS, passwords and access control."""


def _get(config: zenoh.Config, path: str) -> Any:  # JSON: untyped
    return json.loads(config.get_json(path))


def _endpoints(config: zenoh.Config, path: str, mode: str) -> list[str]:
    """Endpoints of ``path``, in either of Zenoh's forms: a list, or one list per mode."""
    endpoints = _get(config, path)
    if isinstance(endpoints, dict):
        endpoints = endpoints.get(mode) or []
    return [str(endpoint) for endpoint in endpoints or []]


def zenoh_config(settings: BusSettings) -> zenoh.Config:
    """The session configuration: the json5 file (if any) first, then the explicit settings.

    Safe by default: the mode is the settings', else the file's, else client when connecting
    (``BusSettings.session_mode``); a client's listen endpoints are cleared (a client never
    listens); a peer or router told nowhere to listen (by flags or file) listens on loopback
    only, not on Zenoh's default of every interface; and a listener beyond loopback without
    TLS, passwords and an ACL raises ``ExposedError``.
    """
    config = zenoh.Config.from_file(str(settings.zenoh_config)) if settings.zenoh_config else zenoh.Config()
    default = zenoh.Config()
    file_mode = _get(config, "mode")
    connects = bool(settings.connect) or bool(_endpoints(config, "connect/endpoints", "client"))
    mode = settings.session_mode(file_mode if isinstance(file_mode, str) else None, connects)
    if mode == "client" and settings.listen:
        raise BusError(f"{settings.zenoh_config} makes this session a client, and a client never listens: "
                       "drop --listen, or run as --mode peer")
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", json.dumps(settings.multicast_scouting))
    if mode == "client":
        config.insert_json5("listen/endpoints", "[]")
    elif settings.listen:
        config.insert_json5("listen/endpoints", json.dumps(list(settings.listen)))
    elif config.get_json("listen/endpoints") == default.get_json("listen/endpoints"):
        config.insert_json5("listen/endpoints", json.dumps([LOOPBACK_LISTEN[mode]]))
    if settings.connect:
        config.insert_json5("connect/endpoints", json.dumps(list(settings.connect)))
    if json.loads(config.get_json("connect/retry")) is None:
        config.insert_json5("connect/retry", json.dumps(RECONNECT_RETRY))
    problems = exposure_problems(
        _endpoints(config, "listen/endpoints", mode),
        authenticated=_get(config, "transport/auth/usrpwd/dictionary_file") is not None,
        acl_enabled=_get(config, "access_control/enabled") is True,
        multicast=settings.multicast_scouting)
    if problems:
        raise ExposedError(f"refusing to listen beyond loopback: {'; '.join(problems)}; {EXPOSURE_HINT}")
    return config


LINGER_S = 0.25
"""Closing a session right after a put can lose what is still queued: close waits this long
after the last put."""


def congestion(lossy: bool) -> zenoh.CongestionControl:
    return zenoh.CongestionControl.DROP if lossy else zenoh.CongestionControl.BLOCK


class Publisher(Generic[M]):
    """Typed publisher on one topic.

    ``reliable`` overrides the topic's loss policy: a camera replaying a file publishes its
    frames reliably (a recording must arrive whole), a live camera lets congestion drop them.
    """

    def __init__(self, bus: ZenohBus, topic: Topic[M], compress: bool, reliable: bool | None) -> None:
        self.topic = topic
        self._bus = bus
        self._compress = compress
        lossy = topic.lossy if reliable is None else not reliable
        self._publisher = bus._session.declare_publisher(
            topic.key, express=True, congestion_control=congestion(lossy))
        if carries_arrays(topic.schema):
            bus.shm.prepare()
        self.sent = 0

    def put(self, message: M) -> None:
        if not isinstance(message, self.topic.schema):
            raise TypeError(f"{self.topic.key} carries {self.topic.schema.__name__}, "
                            f"not {type(message).__name__}")
        self._publisher.put(self._bus.shm.wrap_encoded(encode_parts(message, compress=self._compress)))
        self._bus.last_put = time.monotonic()
        self.sent += 1

    def wait_for_subscribers(self, timeout: float) -> bool:
        """Block until a subscriber matches (so a first message is not lost), up to ``timeout``."""
        return wait_for_matching(self._publisher, timeout)

    def close(self) -> None:
        self._publisher.undeclare()

    def __enter__(self) -> Publisher[M]:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def wait_for_matching(publisher: zenoh.Publisher, timeout: float) -> bool:
    """Block until a subscriber matches ``publisher`` (a put right after a subscriber appears can
    be lost otherwise), up to ``timeout`` s; False on time-out."""
    deadline = time.monotonic() + timeout
    # zenoh 1.10's stub types matching_status as bool; at run time it is a MatchingStatus
    while not publisher.matching_status.matching:  # type: ignore[attr-defined]
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.005)
    return True


class ZenohBus(Subscriptions):
    """One Zenoh session and everything declared on it.

    ``shm_pool_bytes`` sizes the shared memory for large payloads (``ShmPayloads``); 0 leaves
    them to Zenoh's implicit transport optimisation (for comparison in ``lab.bus.bench``).
    """

    def __init__(self, settings: BusSettings, *, shm_pool_bytes: int = SHM_POOL_BYTES) -> None:
        self.settings = settings
        self.keys = Keys(settings.robot_id)
        self.rejects = RejectLog()
        self.max_message_bytes = settings.max_message_bytes
        config = zenoh_config(settings)
        self.mode = json.loads(config.get_json("mode"))
        self.shm = ShmPayloads(shm_pool_bytes > 0 and shm_enabled(config), shm_pool_bytes)
        try:
            self._session = zenoh.open(config)
        except zenoh.ZError as exc:
            raise BusError(f"cannot open Zenoh session ({self.mode}, listen={settings.listen}, "
                           f"connect={settings.connect}): {exc}") from exc
        self._closed = threading.Event()
        self.last_put = float("-inf")

    # --- publish / subscribe -----------------------------------------------------------------
    def publisher(self, topic: Topic[M], *, compress: bool = False,
                  reliable: bool | None = None) -> TypedPublisher[M]:
        return Publisher(self, topic, compress, reliable)

    def _raw_subscriber(self, key_expr: str, offer: Callable[[str, Any], None], lazy: bool = False) -> Closer:
        def on_sample(sample: zenoh.Sample) -> None:
            offer(str(sample.key_expr), sample.payload if lazy else sample.payload.to_bytes())

        subscriber = self._session.declare_subscriber(key_expr, guarded(on_sample, key_expr))
        return Closer(subscriber.undeclare)

    # --- raw publishing (replay) ---------------------------------------------------------------
    def put_raw(self, key: str, payload: bytes, *, lossy: bool = False) -> None:
        """Publish bytes exactly as given (reliably unless ``lossy``)."""
        self._session.put(key, self.shm.wrap(payload), express=True, congestion_control=congestion(lossy))
        self.last_put = time.monotonic()

    # --- queryables ----------------------------------------------------------------------------
    def serve(self, service: Service[Q, R], handler: Callable[[Q], R]) -> Closer:
        """Answer requests on ``service`` with ``handler(request) -> reply``."""

        def on_query(query: zenoh.Query) -> None:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            try:
                request = decode(payload, service.request, max_bytes=self.settings.max_message_bytes)
            except DecodeError as error:
                self.rejects.reject(service.key, error)
                query.reply_err(str(error).encode())
                return
            query.reply(service.key, encode(handler(request)))

        queryable = self._session.declare_queryable(service.key, guarded(on_query, service.key))
        return Closer(queryable.undeclare)

    def request(self, service: Service[Q, R], request: Q, timeout: float = 2.0) -> R:
        """Send ``request`` and return the first valid reply; ``BusError`` if none in time."""
        replies = self._session.get(service.key, payload=encode(request), timeout=timeout)
        errors = []
        for reply in replies:
            ok, err = reply.ok, reply.err
            if ok is None:
                errors.append("empty reply" if err is None else err.payload.to_bytes().decode(errors="replace"))
                continue
            try:
                return decode(ok.payload.to_bytes(), service.reply)
            except DecodeError as error:
                errors.append(str(error))
        raise BusError(f"no valid reply from {service.key} within {timeout} s"
                       + (f": {'; '.join(errors)}" if errors else ""))

    # --- liveliness ----------------------------------------------------------------------------
    def alive(self, service_name: str) -> Closer:
        """Declare that ``service_name`` is alive until the handle is closed (or the process dies)."""
        token = self._session.liveliness().declare_token(self.keys.alive(service_name))
        return Closer(token.undeclare)

    def watch_alive(self, callback: Callable[[str, bool], None]) -> Closer:
        """``callback(service, alive)`` when a service's token appears or vanishes (history too)."""

        def on_sample(sample: zenoh.Sample) -> None:
            callback(self.keys.service_of(str(sample.key_expr)), sample.kind == zenoh.SampleKind.PUT)

        subscriber = self._session.liveliness().declare_subscriber(
            self.keys.all_alive, guarded(on_sample, self.keys.all_alive), history=True)
        return Closer(subscriber.undeclare)

    # --- lifetime ------------------------------------------------------------------------------
    def close(self) -> None:
        if not self._closed.is_set():
            self._closed.set()
            time.sleep(max(0.0, self.last_put + LINGER_S - time.monotonic()))
            self._session.close()

    def __enter__(self) -> ZenohBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
