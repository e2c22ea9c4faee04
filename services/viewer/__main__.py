"""``viewer``: watch a run live in the browser (http://127.0.0.1:8080/) or in Foxglove (ws://127.0.0.1:8765).

    python -m services.viewer --connect tcp/127.0.0.1:7447 --mode client
    python -m services.viewer --host 0.0.0.0 ...   # reachable from other machines: only on a trusted network
"""

from __future__ import annotations

import argparse
import os

from services.viewer.service import ViewerSettings, run_viewer
from shared.runtime import ServiceRuntime
from shared.settings import add_bus_arguments, bus_settings_from_args


def build_parser() -> argparse.ArgumentParser:
    defaults = ViewerSettings()
    parser = argparse.ArgumentParser(prog="viewer", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--host", default=None,
                        help=f"address to bind the page and the WebSocket server to [HF_VIEWER_HOST, {defaults.host}]")
    parser.add_argument("--http-port", type=int, default=defaults.http_port, help="the page's port (0 = any free)")
    parser.add_argument("--ws-port", type=int, default=defaults.ws_port, help="foxglove WebSocket port (0 = any free)")
    parser.add_argument("--no-foxglove", action="store_true", help="the page only, no foxglove WebSocket server")
    parser.add_argument("--max-frame-hz", type=float, default=defaults.max_frame_hz,
                        help="colour frames sent to Foxglove per second, at most")
    parser.add_argument("--jpeg-quality", type=int, default=defaults.jpeg_quality, help="JPEG quality (1-100)")
    add_bus_arguments(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    host = args.host or os.environ.get("HF_VIEWER_HOST") or ViewerSettings().host
    settings = ViewerSettings(host=host, http_port=args.http_port, ws_port=args.ws_port,
                              foxglove=not args.no_foxglove, max_frame_hz=args.max_frame_hz,
                              jpeg_quality=args.jpeg_quality)
    with ServiceRuntime("viewer", bus_settings_from_args(args)) as rt:
        return run_viewer(rt.bus, settings, rt.stopping, rt.counters)


if __name__ == "__main__":
    raise SystemExit(main())
