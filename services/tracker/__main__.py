"""``tracker``: follow one person in the camera frames and say how credible the result is.

    python -m services.tracker [--init-box X,Y,W,H | --init-from-groundtruth]
                               [--no-high-confidence-update] [bus flags: --listen/--connect ...]
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

from services.tracker.credibility import CredibilitySettings
from services.tracker.following import Following, FollowingSettings
from services.tracker.service import AdapterSettings, run
from shared.runtime import ServiceRuntime
from shared.settings import add_bus_arguments, bus_settings_from_args


def _box(text: str) -> tuple[float, float, float, float]:
    try:
        x, y, w, h = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y,W,H (four numbers), got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"box width and height must be positive, got {text!r}")
    return (x, y, w, h)


def _positive(kind: type) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a {kind.__name__}, got {text!r}") from None
        if value <= 0:
            raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
        return value

    return parse


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tracker", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    start = parser.add_mutually_exclusive_group()
    start.add_argument("--init-box", type=_box, metavar="X,Y,W,H",
                       help="start on the first frame with this 0-based box (OTB replays)")
    start.add_argument("--init-from-groundtruth", action="store_true",
                       help="start from the first GroundTruth box on the ground-truth topic")
    parser.add_argument("--no-high-confidence-update", action="store_true",
                        help="learn on every frame, even when PL >= 1 (reproduces the paper's drift)")
    parser.add_argument("--learn-on-low-psr", action="store_true",
                        help="the paper's literal rule: also learn low-PSR frames while PL is still 0")
    parser.add_argument("--recover-from-lost-on-psr", action="store_true",
                        help="the paper's literal rule: PL 2 may return to 0 on PSR and depth, "
                             "without re-identification")
    parser.add_argument("--t-lost", type=_positive(float), metavar="SECONDS",
                        help=f"seconds not credible before re-identification "
                             f"(default {CredibilitySettings().t_lost_s})")
    parser.add_argument("--frame-history", type=_positive(int), metavar="N",
                        help=f"frames kept for inits (default {AdapterSettings().frame_history})")
    parser.add_argument("--max-frame-age", type=_positive(float), metavar="SECONDS",
                        help=f"skip frames older than this by their capture stamp "
                             f"(default {AdapterSettings().freshness.max_age_s})")
    parser.add_argument("--min-box", type=_positive(float), metavar="PX",
                        help=f"refuse init boxes smaller than this inside the image "
                             f"(default {AdapterSettings().boxes.min_size_px})")
    add_bus_arguments(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from services.tracker.eco import (  # heavy (tables, FFT plans): after argparse
        EcoSettings,
        EcoTracker,
    )

    credibility = CredibilitySettings(recover_from_lost_on_psr=args.recover_from_lost_on_psr)
    if args.t_lost is not None:
        credibility = credibility.model_copy(update={"t_lost_s": args.t_lost})
    following_settings = FollowingSettings(credibility=credibility,
                                           high_confidence_update=not args.no_high_confidence_update,
                                           learn_on_low_psr=args.learn_on_low_psr)
    adapter = AdapterSettings(init_box=args.init_box, init_from_groundtruth=args.init_from_groundtruth)
    if args.frame_history is not None:
        adapter = adapter.model_copy(update={"frame_history": args.frame_history})
    if args.max_frame_age is not None:
        adapter = adapter.model_copy(update={"freshness": adapter.freshness.model_copy(
            update={"max_age_s": args.max_frame_age})})
    if args.min_box is not None:
        adapter = adapter.model_copy(update={"boxes": adapter.boxes.model_copy(update={"min_size_px": args.min_box})})
    eco_settings = EcoSettings()
    following = Following(following_settings, lambda: EcoTracker(eco_settings))
    with ServiceRuntime("tracker", bus_settings_from_args(args)) as rt:
        run(rt, following, adapter)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
