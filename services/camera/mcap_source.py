"""A recording made by ``services.recorder`` as a camera source (``--source replay:<file.mcap>``).

Every ``rgbd_frame`` message of the file becomes a frame again (its colour, depth and
intrinsics; the frame is re-stamped and re-numbered by the camera when published). A
``ground_truth`` message recorded right after a frame, with that frame's ``seq`` as
``frame_seq``, is carried along as the frame's truth. Unlike ``services.replay`` (which sends
the recorded bytes unchanged), this goes through the camera, so ``--compress`` and ``--rate``
apply. A torn or damaged file yields every readable frame, then raises ``SourceError`` naming
the file and the frame where reading stopped.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from services.camera.frames import FrameTruth, SourceError, SourceFrame
from shared.codec import DecodeError
from shared.recording.mcapfile import RecordingReader
from shared.schemas import GroundTruth, RGBDFrame


class RecordingSource:
    """Frames of one MCAP recording, in recorded order, paced by their recorded ``stamp_ns``."""

    live = False

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.name = f"replay:{self.path}"
        if not self.path.is_file():
            raise SourceError(self.path, None, "recording not found")
        self.reader = RecordingReader(self.path)

    def _frames(self) -> Iterator[tuple[RGBDFrame, FrameTruth | None]]:
        pending: RGBDFrame | None = None
        truth: FrameTruth | None = None
        index = 0
        for message in self.reader:
            if message.schema_name not in ("rgbd_frame", "ground_truth"):
                continue
            try:
                decoded = message.decode()
            except DecodeError as error:
                raise SourceError(self.path, index,
                                  f"undecodable {message.schema_name} on {message.key}: {error}") from None
            if isinstance(decoded, RGBDFrame):
                if pending is not None:
                    yield pending, truth
                    index += 1
                pending, truth = decoded, None
            elif isinstance(decoded, GroundTruth) and pending is not None and decoded.frame_seq == pending.seq:
                truth = FrameTruth(decoded.target_box)
        if pending is not None:
            yield pending, truth
            index += 1
        if self.reader.damage:
            problems = len(self.reader.damage)
            raise SourceError(self.path, index, f"recording damaged ({problems} problem(s), {index} frames read): "
                                                f"{self.reader.damage[0]}")

    def __iter__(self) -> Iterator[SourceFrame]:
        for index, (frame, truth) in enumerate(self._frames()):
            yield SourceFrame(index, frame.stamp_ns, frame.rgb, frame.depth, frame.intrinsics, truth)

    def close(self) -> None:
        """Nothing to release: the file is opened by each iteration."""
