"""``camera``: publish RGB-D frames on the bus (``camera --source otb:/data/Girl [--rate 30] [--compress]``)."""

from __future__ import annotations

import logging
from collections.abc import Sequence

from pydantic import BaseModel, ConfigDict, Field

from services.camera.frames import SourceError
from services.camera.service import CameraSettings, run_camera
from services.camera.sources import SourceOptions, open_source
from shared.node import Node, run_node
from shared.runtime import ServiceRuntime

log = logging.getLogger("humanfollow.camera")


class CameraNodeSettings(BaseModel):
    """What the camera publishes, and the options of the source kinds that have some."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    camera: CameraSettings = Field(description="source and publishing", json_schema_extra={"cli": "flatten"})
    options: SourceOptions = Field(default_factory=SourceOptions, description="per source kind",
                                   json_schema_extra={"cli": "flatten"})


def _run(rt: ServiceRuntime, settings: CameraNodeSettings) -> int:
    try:
        source = open_source(settings.camera.source, settings.options)
    except SourceError as error:
        log.error("cannot open camera source: %s", error)
        return 1
    log.info("camera: publishing %s on %s%s", source.name, rt.keys.frames.key,
             " (compressed)" if settings.camera.compress else "")
    return run_camera(rt.bus, source, settings.camera, rt.stopping, rt.counters)


NODE = Node(
    name="camera", summary="Publish RGB-D frames (and a dataset's ground truth) from a device, dataset or recording.",
    settings=CameraNodeSettings, run=_run, outputs=("frames", "ground_truth"),
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(NODE, argv)


if __name__ == "__main__":
    raise SystemExit(main())
