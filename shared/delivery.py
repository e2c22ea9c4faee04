"""Receive-side machinery common to the Zenoh bus and the in-memory bus.

Both transports hand raw payloads to the objects here; decoding, validation, drop and reject
counting and rate-limited logging happen in one place, so the two buses behave alike.
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from collections.abc import Callable
from typing import Generic, Protocol, Self, TypeVar

from shared.codec import DecodeError, decode, peek_type
from shared.keys import Topic
from shared.schemas import Message

log = logging.getLogger("humanfollow.bus")

M = TypeVar("M", bound=Message)
M_contra = TypeVar("M_contra", bound=Message, contravariant=True)


class TypedPublisher(Protocol[M_contra]):
    """The publish side both buses hand out (``shared.bus.Publisher``, ``shared.membus.MemoryPublisher``)."""

    def put(self, message: M_contra) -> None: ...

    def wait_for_subscribers(self, timeout: float) -> bool: ...

    def close(self) -> None: ...

    def __enter__(self) -> Self: ...

    def __exit__(self, *exc: object) -> None: ...


class RejectLog:
    """Counts undecodable messages; logs each (key, reason-kind) at most once per ``period`` s."""

    def __init__(self, period: float = 10.0) -> None:
        self.period = period
        self.count = 0
        self._last: dict[tuple[str, str], float] = {}
        self._suppressed: collections.Counter[tuple[str, str]] = collections.Counter()
        self._lock = threading.Lock()

    def reject(self, key: str, error: DecodeError) -> None:
        reason = str(error)
        kind = reason.split(":", 1)[0][:60]
        now = time.monotonic()
        with self._lock:
            self.count += 1
            last = self._last.get((key, kind))
            if last is not None and now - last < self.period:
                self._suppressed[(key, kind)] += 1
                return
            self._last[(key, kind)] = now
            suppressed = self._suppressed.pop((key, kind), 0)
        more = f" ({suppressed} more like it suppressed)" if suppressed else ""
        log.error("rejected message on %s: %s%s", key, reason, more)


class Decoder(Generic[M]):
    """Decodes payloads of one topic, counting and logging the bad ones."""

    def __init__(self, schema: type[M], rejects: RejectLog, max_bytes: int) -> None:
        self.schema = schema
        self.rejects = rejects
        self.max_bytes = max_bytes

    def __call__(self, key: str, payload: bytes) -> M | None:
        try:
            return decode(payload, self.schema, max_bytes=self.max_bytes)
        except DecodeError as error:
            self.rejects.reject(key, error)
            return None


class _Subscription:
    """What both subscription kinds share: counters, a condition, and the transport handle.

    The bus attaches ``on_close`` (undeclaring the transport subscriber) once it has declared
    it, since the subscriber needs the subscription's ``offer`` first.
    """

    def __init__(self, decoder: Decoder) -> None:
        self._decoder = decoder
        self._cond = threading.Condition()
        self.on_close: Callable[[], None] = lambda: None
        self.received = 0
        self.dropped = 0

    def close(self) -> None:
        self.on_close()

    def __enter__(self):  # noqa: ANN204 - returns the subclass instance
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Payload(Protocol):
    """A payload still in the transport's buffer (Zenoh's ``ZBytes``): copied out only when read."""

    def __len__(self) -> int: ...

    def to_bytes(self) -> bytes: ...


class Latest(_Subscription, Generic[M]):
    """Keeps only the newest unread payload; older unread ones are dropped and counted.

    Payloads are decoded when read, so a frame that is overwritten is never decoded. A lazy
    subscription (``Subscriptions.latest(topic, lazy=True)``) keeps it in the transport's buffer
    until then, so an overwritten frame is not even copied, nor one the reader ``skip``s unread.
    """

    def __init__(self, decoder: Decoder[M]) -> None:
        super().__init__(decoder)
        self._slot: tuple[str, bytes | Payload] | None = None
        self.skipped = 0
        """Payloads the reader dropped unread (``skip`` of :meth:`get`)."""
        self.last_size = 0
        """Size in bytes of the last payload read (decoded, whether valid or not)."""

    def offer(self, key: str, payload: bytes | Payload) -> None:
        with self._cond:
            self.received += 1
            if self._slot is not None:
                self.dropped += 1
            self._slot = (key, payload)
            self._cond.notify()

    @property
    def waiting(self) -> bool:
        """Whether a message arrived since the last read (it is not decoded here)."""
        with self._cond:
            return self._slot is not None

    def get(self, timeout: float | None = None, skip: Callable[[int], bool] | None = None) -> M | None:
        """The newest message not yet read, waiting up to ``timeout`` s; None if none arrived.

        ``skip(size)``, asked with the payload's size in bytes, True: the payload is dropped
        unread (counted in ``skipped``) and None returned."""
        with self._cond:
            if self._slot is None:
                self._cond.wait(timeout)
            item, self._slot = self._slot, None
            if item is not None and skip is not None and skip(len(item[1])):
                self.skipped += 1
                return None
        if item is None:
            return None
        key, payload = item
        self.last_size = len(payload)
        return self._decoder(key, payload if isinstance(payload, bytes) else payload.to_bytes())


class Queue(_Subscription, Generic[M]):
    """A bounded FIFO of decoded messages for events; on overflow the oldest is dropped."""

    def __init__(self, decoder: Decoder[M], maxsize: int) -> None:
        super().__init__(decoder)
        self._items: collections.deque[M] = collections.deque()
        self._maxsize = maxsize

    def offer(self, key: str, payload: bytes) -> None:
        message = self._decoder(key, payload)
        if message is None:
            return
        with self._cond:
            self.received += 1
            if len(self._items) >= self._maxsize:
                self._items.popleft()
                self.dropped += 1
                log.warning("queue on %s full (%d): dropped the oldest message", key, self._maxsize)
            self._items.append(message)
            self._cond.notify()

    def get(self, timeout: float | None = None) -> M | None:
        with self._cond:
            if not self._items:
                self._cond.wait(timeout)
            return self._items.popleft() if self._items else None

    def drain(self) -> list[M]:
        with self._cond:
            items = list(self._items)
            self._items.clear()
        return items


def guarded(callback: Callable[..., None], what: str) -> Callable[..., None]:
    """Wrap a user callback run on a transport thread: Zenoh would swallow its exceptions."""

    def run(*args: object) -> None:
        try:
            callback(*args)
        except Exception:  # the transport thread must survive; the error is logged in full
            log.exception("callback for %s failed", what)

    return run


class Closer:
    """A context-manager handle that runs ``close`` once."""

    def __init__(self, close: Callable[[], None]) -> None:
        self._close = close
        self._closed = False

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._close()

    def __enter__(self) -> Closer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Subscriptions:
    """The subscribe side of a bus, built on one transport primitive, ``_raw_subscriber``.

    ``ZenohBus`` and ``MemoryBus`` differ only in how raw payloads reach ``offer``; typed
    latest-only and queued subscriptions, callbacks and raw taps are the same code for both.
    """

    rejects: RejectLog
    max_message_bytes: int
    delivered: int = 0
    """Payloads that reached any subscription of this bus (counted on the transport's thread):
    the ``inputs`` of ``Health``, which still advance while the service's own loop is stuck."""

    def _raw_subscriber(self, key_expr: str, offer: Callable[[str, bytes], None], lazy: bool = False) -> Closer:
        """Hand every payload on ``key_expr`` to ``offer``: as ``bytes``, or with ``lazy`` as a
        :class:`Payload` not yet copied out of the transport (where the transport has one)."""
        raise NotImplementedError

    def _counted(self, offer: Callable[[str, bytes], None]) -> Callable[[str, bytes], None]:
        def count_and_offer(key: str, payload: bytes) -> None:
            self.delivered += 1
            offer(key, payload)

        return count_and_offer

    @property
    def rejected(self) -> int:
        """Messages that failed to decode on any subscription of this bus."""
        return self.rejects.count

    def _decoder(self, topic: Topic[M]) -> Decoder[M]:
        return Decoder(topic.schema, self.rejects, self.max_message_bytes)

    def latest(self, topic: Topic[M], lazy: bool = False) -> Latest[M]:
        """Latest-only subscription (for frames): never hands out a stale message. ``lazy``: a
        payload is copied out of the transport only when read (for a reader that skips most)."""
        latest = Latest(self._decoder(topic))
        latest.on_close = self._raw_subscriber(topic.key, self._counted(latest.offer), lazy).close
        return latest

    def queue(self, topic: Topic[M], maxsize: int = 256) -> Queue[M]:
        """FIFO subscription (for events)."""
        queue = Queue(self._decoder(topic), maxsize)
        queue.on_close = self._raw_subscriber(topic.key, self._counted(queue.offer)).close
        return queue

    def subscribe(self, topic: Topic[M], callback: Callable[[M], None]) -> Closer:
        """Run ``callback(message)`` on the transport's thread for every valid message (keep it short)."""
        decoder = self._decoder(topic)

        def offer(key: str, payload: bytes) -> None:
            message = decoder(key, payload)
            if message is not None:
                callback(message)

        return self._raw_subscriber(topic.key, self._counted(offer))

    def subscribe_raw(self, key_expr: str, callback: Callable[[str, bytes, str | None], None]) -> Closer:
        """``callback(key, payload, type)`` for every payload; ``type`` is None if undecodable."""

        def offer(key: str, payload: bytes) -> None:
            try:
                kind: str | None = peek_type(payload, self.max_message_bytes)
            except DecodeError as error:
                self.rejects.reject(key, error)
                kind = None
            callback(key, payload, kind)

        return self._raw_subscriber(key_expr, self._counted(offer))
