"""Rewrite a recording in another layout or with other image settings (and measure the size).

    python -m lab.recorder.transcode in.mcap out.mcap                       # Foxglove layout, defaults
    python -m lab.recorder.transcode raw.mcap fox.mcap --depth 16UC1 --jpeg-quality 80
    python -m lab.recorder.transcode fox.mcap raw.mcap --codec raw

Every bus message of ``in.mcap`` (either layout) is rebuilt and written again with its
recorded receive time; a JPEG colour image is decoded and encoded again (a second lossy pass),
everything else is carried exactly. Prints the sizes and the time taken.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from shared.recording.mcapfile import RecordingReader, RecordingWriter, WriterSettings


def transcode(source: Path, target: Path, settings: WriterSettings) -> tuple[int, int]:
    """(messages written, messages that could not be rebuilt)."""
    reader = RecordingReader(source)
    writer = RecordingWriter(settings.model_copy(update={"path": target, "flush_interval_s": 1e9}))
    skipped = 0
    try:
        for recorded in reader:
            try:
                message = recorded.decode()
            except ValueError:
                skipped += 1
                continue
            writer.write_message(recorded.key, message, recorded.log_time_ns)
    finally:
        writer.close()
    return writer.messages_written, skipped


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lab.recorder.transcode", description=__doc__.splitlines()[0])
    parser.add_argument("source", type=Path)
    parser.add_argument("target", type=Path)
    parser.add_argument("--codec", choices=("foxglove", "raw"), default="foxglove")
    parser.add_argument("--color", choices=("jpeg", "rgb8"), default="jpeg")
    parser.add_argument("--jpeg-quality", type=int, default=75)
    parser.add_argument("--depth", choices=("16UC1", "png"), default="16UC1")
    parser.add_argument("--compression-level", type=int,
                        default=WriterSettings.model_fields["compression_level"].default,
                        help="zstd level of the chunks (default %(default)s; 0 = zstd's default, 3)")
    args = parser.parse_args(argv)
    settings = WriterSettings(path=args.target, codec=args.codec, color=args.color, jpeg_quality=args.jpeg_quality,
                              depth=args.depth, compression_level=args.compression_level)
    start = time.process_time()
    written, skipped = transcode(args.source, args.target, settings)
    seconds = time.process_time() - start
    before, after = args.source.stat().st_size, args.target.stat().st_size
    print(f"{args.source} ({before / 1e6:.1f} MB) -> {args.target} ({after / 1e6:.1f} MB, {after / before:.2f}x): "
          f"{written} messages, {skipped} not rebuilt, {seconds:.0f} s CPU")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
