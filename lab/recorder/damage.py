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

from services.recorder.mcapfile import RecordingReader


@dataclass(frozen=True)
class Survival:
    intact: int
    kept: int
    problems: int

    @property
    def share(self) -> float:
        return self.kept / self.intact if self.intact else 0.0


def decodable_messages(path: Path) -> tuple[int, int]:
    """(bus messages that decode, problems reported) of a recording."""
    reader = RecordingReader(path)
    kept = 0
    for message in reader:
        try:
            message.decode()
        except ValueError:
            continue
        kept += 1
    return kept, len(reader.damage)


def flip_bytes(data: bytes, flips: int, seed: int) -> bytes:
    damaged = bytearray(data)
    rng = random.Random(seed)
    for offset in rng.sample(range(len(damaged)), flips):
        damaged[offset] ^= 1 << rng.randrange(8)
    return bytes(damaged)


def survival(path: Path, flips: int, seed: int, intact: int | None = None) -> Survival:
    if intact is None:
        intact = decodable_messages(path)[0]
    with tempfile.TemporaryDirectory() as folder:
        copy = Path(folder) / path.name
        copy.write_bytes(flip_bytes(path.read_bytes(), flips, seed))
        kept, problems = decodable_messages(copy)
    return Survival(intact, kept, problems)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.recorder.damage", description=__doc__.splitlines()[0])
    parser.add_argument("recording", type=Path)
    parser.add_argument("--flips", type=int, default=200, help="bytes to damage (one random bit each)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    args = parser.parse_args(argv)
    intact = decodable_messages(args.recording)[0]
    worst = 1.0
    for seed in args.seeds:
        result = survival(args.recording, args.flips, seed, intact)
        worst = min(worst, result.share)
        print(f"{args.recording} seed {seed}: {result.kept} of {result.intact} messages read "
              f"({result.share:.2%}), {result.problems} problems reported")
    print(f"worst: {worst:.2%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
