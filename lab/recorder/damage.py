"""How much of a recording survives random damage: flip bits, read it back, count.

    python -m lab.recorder.damage reports/turn_and_fast/recording.mcap --flips 200 --seeds 1 2 3

Each seed flips one random bit in each of ``--flips`` distinct random bytes of a copy of the
file, reads the copy with the recorder's ``RecordingReader`` and counts the bus messages that
still decode, against the intact file. Prints one line per seed and the worst share.
"""

from __future__ import annotations

import argparse
import random
import tempfile
from dataclasses import dataclass
from pathlib import Path

from shared.recording.mcapfile import RecordingReader


@dataclass(frozen=True)
class Survival:
    intact: int
    kept: int
    problems: int
    intact_frames: int = 0
    kept_frames: int = 0
    depth_lost: int = 0
    """frames read without their depth image (its chunk destroyed; counted in ``kept_frames``)"""

    @property
    def share(self) -> float:
        return self.kept / self.intact if self.intact else 0.0

    @property
    def share_without_frames(self) -> float:
        others = self.intact - self.intact_frames
        return (self.kept - self.kept_frames) / others if others else 0.0


def decodable_messages(path: Path) -> tuple[int, int]:
    """(bus messages that decode, problems reported) of a recording."""
    kept, _frames, problems, _lost = _count(path)
    return kept, problems


def _count(path: Path) -> tuple[int, int, int, int]:
    """(bus messages that decode, of which frames, problems reported, frames without their lost depth)."""
    reader = RecordingReader(path)
    kept = frames = 0
    for message in reader:
        try:
            message.decode()
        except ValueError:
            continue
        kept += 1
        frames += message.schema_name == "rgbd_frame"
    return kept, frames, len(reader.damage), reader.frames_depth_lost


def flip_bytes(data: bytes, flips: int, seed: int) -> bytes:
    damaged = bytearray(data)
    rng = random.Random(seed)
    for offset in rng.sample(range(len(damaged)), flips):
        damaged[offset] ^= 1 << rng.randrange(8)
    return bytes(damaged)


def survival(path: Path, flips: int, seed: int, intact: tuple[int, int] | None = None) -> Survival:
    """What survives ``flips`` flipped bytes; ``intact`` = (messages, frames) of the file as it is."""
    if intact is None:
        intact = _count(path)[:2]
    with tempfile.TemporaryDirectory() as folder:
        copy = Path(folder) / path.name
        copy.write_bytes(flip_bytes(path.read_bytes(), flips, seed))
        kept, frames, problems, depth_lost = _count(copy)
    return Survival(intact[0], kept, problems, intact[1], frames, depth_lost)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.recorder.damage", description=__doc__.splitlines()[0])
    parser.add_argument("recording", type=Path)
    parser.add_argument("--flips", type=int, default=200, help="bytes to damage (one random bit each)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    args = parser.parse_args(argv)
    intact = _count(args.recording)[:2]
    worst = 1.0
    for seed in args.seeds:
        result = survival(args.recording, args.flips, seed, intact)
        worst = min(worst, result.share)
        print(f"{args.recording} seed {seed}: {result.kept} of {result.intact} messages read "
              f"({result.share:.2%}); frames {result.kept_frames} of {result.intact_frames} "
              f"({result.depth_lost} without their depth image), other messages "
              f"{result.share_without_frames:.2%}; {result.problems} problems reported")
    print(f"worst: {worst:.2%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
