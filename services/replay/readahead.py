"""Read the recording on a thread of its own, a few messages ahead of the replay loop.

A Foxglove recording's frame costs real work before it can be sent: its zstd chunk decompressed,
its JPEG decoded, the bus payload built (about 8 ms a frame on an idle core, 27 ms at load 12;
measured with a plain read of a demo recording). Done in the replay loop, that work came after
the tracker's answer to the previous frame, so every frame waited for the tracker *and then* for
its own decoding. Here the next messages are ready while the loop waits (zstd, OpenCV and the
payload's copy release the GIL), so on two cores the decoding overlaps the tracker's work.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Iterator
from types import TracebackType

from shared.codec import DecodeError
from shared.recording.mcapfile import RecordedMessage

_END = object()


class ReadAhead:
    """``(message, payload or DecodeError)`` of the messages ``keep`` accepts, read ``depth`` ahead.

    An error of the reading itself (not a message's ``DecodeError``) is raised in the consumer.
    ``close`` (or leaving the ``with``) stops the thread.
    """

    def __init__(self, messages: Iterator[RecordedMessage], keep: Callable[[RecordedMessage], bool],
                 depth: int = 32) -> None:
        self._messages = messages
        self._keep = keep
        self._queue: queue.Queue[object] = queue.Queue(maxsize=depth)
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._read, name="replay-readahead", daemon=True)

    def __enter__(self) -> ReadAhead:
        self._thread.start()
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.close()

    def _put(self, item: object) -> bool:
        while not self._closed.is_set():
            try:
                self._queue.put(item, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def _read(self) -> None:
        try:
            for message in self._messages:
                if not self._keep(message):
                    continue
                try:
                    item: tuple[RecordedMessage, bytes | DecodeError] = (message, message.payload)
                except DecodeError as error:
                    item = (message, error)
                if not self._put(item):
                    return
        except Exception as error:  # noqa: BLE001 - handed to the consumer, which raises it
            self._put(error)
            return
        self._put(_END)

    def __iter__(self) -> Iterator[tuple[RecordedMessage, bytes | DecodeError]]:
        while True:
            item = self._queue.get()
            if item is _END:
                return
            if isinstance(item, Exception):
                raise item
            yield item  # type: ignore[misc]

    def close(self) -> None:
        self._closed.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
