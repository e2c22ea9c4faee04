"""``python -m services.recorder --out rec.mcap [--keys EXPR ...]``"""

from __future__ import annotations

import argparse
from pathlib import Path

from services.recorder.mcapfile import WriterSettings
from services.recorder.service import RecorderSettings, run_recorder
from shared.runtime import ServiceRuntime
from shared.settings import add_bus_arguments, bus_settings_from_args


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="recorder", description="Record bus traffic to MCAP.")
    parser.add_argument("--out", type=Path, required=True, help="output .mcap file")
    parser.add_argument("--keys", nargs="*", default=[],
                        help="key expressions to record (default: humanfollow/<robot-id>/**)")
    parser.add_argument("--chunk-size", type=int, default=256 * 1024, help="MCAP chunk size in bytes")
    parser.add_argument("--flush-interval", type=float, default=0.05,
                        help="seconds of data at most lost if the recorder is killed")
    parser.add_argument("--codec", choices=("foxglove", "raw"), default="foxglove",
                        help="foxglove: Foxglove's schemas, readable by any MCAP tool; raw: the bus bytes, byte-exact")
    parser.add_argument("--color", choices=("jpeg", "rgb8"), default="jpeg",
                        help="foxglove codec: colour frames as JPEG or lossless rgb8")
    parser.add_argument("--jpeg-quality", type=int, default=75, help="foxglove codec: JPEG quality (1-100)")
    parser.add_argument("--depth", choices=("16UC1", "png"), default="16UC1",
                        help="foxglove codec: depth as 16UC1 (zstd chunks) or 16-bit PNG (12 %% smaller, "
                             "but a damaged byte loses the frame); both lossless")
    parser.add_argument("--compression-level", type=int, default=6, help="foxglove codec: zstd level (0 = 3)")
    parser.add_argument("--no-view-channels", action="store_true",
                        help="foxglove codec: no box annotations, poses, transforms, routes")
    parser.add_argument("--compression", choices=("auto", "none", "zstd", "lz4"), default="auto",
                        help="chunk compression (auto: zstd for foxglove, none for raw)")
    parser.add_argument("--max-size-mb", type=float, default=0.0,
                        help="rotate to a new file after this size (0 = never)")
    parser.add_argument("--max-duration", type=float, default=0.0, help="rotate after this many seconds (0 = never)")
    parser.add_argument("--queue-size", type=int, default=512, help="messages buffered between bus and disk")
    add_bus_arguments(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    writer = WriterSettings(path=args.out, codec=args.codec, color=args.color, jpeg_quality=args.jpeg_quality,
                            depth=args.depth, compression_level=args.compression_level,
                            view_channels=not args.no_view_channels, chunk_size=args.chunk_size,
                            flush_interval_s=args.flush_interval,
                            compression=args.compression, max_bytes=round(args.max_size_mb * 1024 * 1024),
                            max_duration_s=args.max_duration)
    settings = RecorderSettings(writer=writer, key_exprs=tuple(args.keys), queue_size=args.queue_size)
    with ServiceRuntime("recorder", bus_settings_from_args(args)) as rt:
        return run_recorder(rt.bus, settings, rt.stopping, rt.counters)


if __name__ == "__main__":
    raise SystemExit(main())
