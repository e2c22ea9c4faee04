"""An in-process bus with the interface of ``shared.bus.ZenohBus``, for unit tests.

Messages are really encoded and decoded (so schema validation and reject counting behave as on
the wire) and delivered synchronously, in the publisher's thread, to every matching
subscription. Several adapters under test can share one ``MemoryBus`` as if it were a network.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

from shared.bus import BusError
from shared.codec import DEFAULT_MAX_BYTES, DecodeError, decode, encode
from shared.delivery import Closer, RejectLog, Subscriptions, TypedPublisher, guarded
from shared.keys import Keys, Service, Topic
from shared.schemas import Message

M = TypeVar("M", bound=Message)
Q = TypeVar("Q", bound=Message)
R = TypeVar("R", bound=Message)


def key_matches(expression: str, key: str) -> bool:
    """Zenoh key-expression matching for ``*`` (one chunk) and ``**`` (any number of chunks)."""

    def match(pattern: list[str], chunks: list[str]) -> bool:
        if not pattern:
            return not chunks
        head, rest = pattern[0], pattern[1:]
        if head == "**":
            return any(match(rest, chunks[i:]) for i in range(len(chunks) + 1))
        return bool(chunks) and (head == "*" or head == chunks[0]) and match(rest, chunks[1:])

    return match(expression.split("/"), key.split("/"))


class MemoryPublisher(Generic[M]):
    def __init__(self, bus: MemoryBus, topic: Topic[M], compress: bool) -> None:
        self.topic = topic
        self._bus = bus
        self._compress = compress
        self.sent = 0

    def put(self, message: M) -> None:
        if not isinstance(message, self.topic.schema):
            raise TypeError(f"{self.topic.key} carries {self.topic.schema.__name__}, "
                            f"not {type(message).__name__}")
        self._bus.put_raw(self.topic.key, encode(message, compress=self._compress))
        self.sent += 1

    def wait_for_subscribers(self, timeout: float) -> bool:
        return self._bus.wait_for_match(self.topic.key, timeout)

    def close(self) -> None:
        """Nothing to release in memory."""

    def __enter__(self) -> MemoryPublisher[M]:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MemoryBus(Subscriptions):
    """A network in one process."""

    def __init__(self, robot_id: str = "robot1", max_message_bytes: int = DEFAULT_MAX_BYTES) -> None:
        self.keys = Keys(robot_id)
        self.rejects = RejectLog()
        self.max_message_bytes = max_message_bytes
        self._subscribers: list[tuple[str, Callable[[str, bytes], None]]] = []
        self._services: dict[str, Callable[[bytes], bytes]] = {}
        self._alive: dict[str, int] = {}
        self._watchers: list[Callable[[str, bool], None]] = []
        self._lock = threading.RLock()
        self._matched = threading.Condition(self._lock)

    def _raw_subscriber(self, key_expr: str, offer: Callable[[str, bytes], None], lazy: bool = False) -> Closer:
        """Payloads are ``bytes`` already: ``lazy`` changes nothing."""
        entry = (key_expr, guarded(offer, key_expr))
        with self._lock:
            self._subscribers.append(entry)
            self._matched.notify_all()

        def remove() -> None:
            with self._lock:
                self._subscribers.remove(entry)

        return Closer(remove)

    def wait_for_match(self, key: str, timeout: float, count: int = 1) -> bool:
        """Wait until at least ``count`` subscribers match ``key``; False on timeout."""
        with self._matched:
            return self._matched.wait_for(
                lambda: sum(key_matches(expr, key) for expr, _ in self._subscribers) >= count, timeout)

    def publisher(self, topic: Topic[M], *, compress: bool = False,
                  reliable: bool | None = None) -> TypedPublisher[M]:
        """``reliable`` is accepted for interface parity: memory never loses a message."""
        return MemoryPublisher(self, topic, compress)

    def put_raw(self, key: str, payload: bytes, *, lossy: bool = False) -> None:
        with self._lock:
            targets = [offer for expr, offer in self._subscribers if key_matches(expr, key)]
        for offer in targets:
            offer(key, bytes(payload))

    def serve(self, service: Service[Q, R], handler: Callable[[Q], R]) -> Closer:
        def answer(payload: bytes) -> bytes:
            request = decode(payload, service.request, max_bytes=self.max_message_bytes)
            return encode(handler(request))

        with self._lock:
            self._services[service.key] = answer

        def remove() -> None:
            with self._lock:
                self._services.pop(service.key, None)

        return Closer(remove)

    def request(self, service: Service[Q, R], request: Q, timeout: float = 2.0) -> R:
        with self._lock:
            answer = self._services.get(service.key)
        if answer is None:
            raise BusError(f"no valid reply from {service.key}: nobody serves it")
        try:
            return decode(answer(encode(request)), service.reply)
        except DecodeError as error:
            raise BusError(f"no valid reply from {service.key}: {error}") from None

    def alive(self, service_name: str) -> Closer:
        self._set_alive(service_name, +1)
        return Closer(lambda: self._set_alive(service_name, -1))

    def _set_alive(self, service_name: str, delta: int) -> None:
        with self._lock:
            before = self._alive.get(service_name, 0)
            self._alive[service_name] = before + delta
            changed = (before == 0) != (before + delta == 0)
            watchers = list(self._watchers)
        if changed:
            for watcher in watchers:
                watcher(service_name, before == 0)

    def watch_alive(self, callback: Callable[[str, bool], None]) -> Closer:
        callback = guarded(callback, "liveliness")
        with self._lock:
            self._watchers.append(callback)
            present = [name for name, count in self._alive.items() if count > 0]
        for name in present:
            callback(name, True)

        def remove() -> None:
            with self._lock:
                self._watchers.remove(callback)

        return Closer(remove)

    def close(self) -> None:
        with self._lock:
            self._subscribers.clear()
            self._services.clear()

    def __enter__(self) -> MemoryBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
