"""``tracker``: follow one person in the camera frames and say how credible the result is.

    tracker [--init-box X,Y,W,H | --init-from-groundtruth] [--no-high-confidence-update] [bus flags]
"""

from __future__ import annotations

from collections.abc import Sequence

from pydantic import BaseModel, ConfigDict, Field

from services.tracker.adapter_settings import AdapterSettings
from services.tracker.cores import tracker_factory
from services.tracker.eco.settings import EcoSettings
from services.tracker.following import Following, FollowingSettings
from services.tracker.service import run
from shared.node import Input, Node, run_node
from shared.runtime import ServiceRuntime


class TrackerNodeSettings(BaseModel):
    """The adapter (how tracking starts), the per-frame logic (credibility, learning) and ECO-HC."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    adapter: AdapterSettings = Field(default_factory=AdapterSettings, description="start and feeding",
                                     json_schema_extra={"cli": "flatten"})
    following: FollowingSettings = Field(default_factory=FollowingSettings, description="credibility, learning",
                                         json_schema_extra={"cli": "flatten"})
    eco: EcoSettings = Field(default_factory=EcoSettings, description="the ECO-HC tracker")


def _run(rt: ServiceRuntime, settings: TrackerNodeSettings) -> None:
    # the core settings.following.tracker names, configured from its part of settings (eco)
    following = Following(settings.following, tracker_factory(settings.following.tracker, settings))
    run(rt, following, settings.adapter)


NODE = Node(
    name="tracker", summary="Follow one person in the camera frames (ECO-HC) and say how credible the result is "
                            "(PSR, PSR_Aver, depth: PL 0/1/2).",
    settings=TrackerNodeSettings, run=_run,
    inputs=(Input("frames", "latest"), Input("target_init"), Input("reacquired"), Input("identity_check"),
            Input("ground_truth", optional=True)),
    outputs=("tracks",), serves=("tracker_init",),
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(NODE, argv)


if __name__ == "__main__":
    raise SystemExit(main())
