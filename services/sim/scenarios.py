"""Scenarios as files: a world (map), its people and their scripts, in YAML.

A scenario file is one :class:`Scenario` written out (``services/sim/scenario_files/*.yaml`` are
the shipped ones; ``distractor.yaml`` shows every kind of field)::

    name: my_scenario
    suite: extra                 # paper: one of the paper's experiments, ./run demo runs them
    description: what happens
    map_name: hall               # a map of services/sim/maps/, or a map file (relative to this file)
    duration_s: 20.0
    robot_start: [1.0, -2.8, 0.0]            # x, y (m), yaw (deg) in the map
    people:
      - person_id: target
        is_target: true
        looks: {face: astronaut, shirt: {pattern: stripes, colour: [196, 38, 44]}}
        script:
          start: [3.0, -2.8]
          start_yaw_deg: 180.0
          actions:
            - {kind: pause, seconds: 2.0}
            - {kind: walk, to: [7.6, -2.8], speed: 1.2}
            - {kind: repeat, times: 3, actions: [{kind: turn, yaw_deg: 90}, {kind: pause, seconds: 1}]}

Every named scenario starts with the target standing about 2 m in front of the robot, facing it,
for two seconds (face enrolment and tracker initialisation), then plays its script. The seed varies
the walking pace (+-5 %), textures and sensor noise, never the plot. ``python -m services.sim
--scenario-file F.yaml [--map-file M.yaml]`` runs a file of one's own; a bad file is refused with
its path and what is wrong in it (:class:`ScenarioFileError`) before anything runs.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Literal

import pydantic
import yaml
from pydantic import BaseModel, ConfigDict, Field

from services.sim.body import Appearance
from services.sim.walking import Script
from services.sim.world import load_map

SCENARIO_DIR = Path(__file__).parent / "scenario_files"
"""The named scenarios, one file each (package data)."""


class PersonSpec(BaseModel):
    """One person of a scenario."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    person_id: str = Field(description="name used in ground truth")
    looks: Appearance = Field(description="clothes, face, hair")
    script: Script = Field(description="what the person does")
    is_target: bool = Field(default=False, description="the person the robot must follow")


class Scenario(BaseModel):
    """A world, its people and how the robot behaves when driven open-loop."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str
    description: str
    suite: Literal["paper", "extra"] = Field(default="extra", description="paper: one of the paper's experiments "
                                                                           "(./run demo runs them); extra: by name")
    map_name: str = Field(description="map in services/sim/maps/, or a map file's path")
    duration_s: float = Field(gt=0, description="length of the scenario, sim seconds")
    robot_start: tuple[float, float, float] = Field(description="x, y (m), yaw (deg) in the map")
    people: tuple[PersonSpec, ...]
    follow_distance_m: float = Field(default=1.6, gt=0, description="open-loop follower keeps this gap")
    follow_max_speed: float = Field(default=0.8, gt=0, description="open-loop follower speed cap, m/s")
    leash_m: float = Field(default=100.0, gt=0, description="open-loop follower stays this close to its start")
    follow_pursuit: bool = Field(default=False, description="open-loop follower drives straight at the target with "
                                                            "the motion service's law instead of along its trail")

    @pydantic.model_validator(mode="after")
    def _one_target(self) -> Scenario:
        targets = [p.person_id for p in self.people if p.is_target]
        if len(targets) != 1:
            raise ValueError(f"a scenario has exactly one person with is_target: true, this one has {len(targets)}"
                             f"{': ' + ', '.join(targets) if targets else ''}")
        ids = [p.person_id for p in self.people]
        if len(set(ids)) != len(ids):
            raise ValueError(f"person_id must be unique, got {ids}")
        return self


class ScenarioFileError(ValueError):
    """A scenario or map file that cannot be used: its path and what is wrong in it."""


def _read_yaml(path: Path, what: str) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise ScenarioFileError(f"{what} file {path}: cannot be read ({error.strerror or error})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ScenarioFileError(f"{what} file {path}: not valid YAML: {error}") from None
    if not isinstance(data, dict):
        raise ScenarioFileError(f"{what} file {path}: expected a mapping of fields at the top, "
                                f"got {type(data).__name__}")
    return data


def _problems(error: pydantic.ValidationError) -> str:
    return "; ".join(f"{'.'.join(str(p) for p in e['loc']) or '(top)'}: {e['msg']}" for e in error.errors())


def _resolve_map(map_name: str, base: Path) -> str:
    """A map name stays a name; a map file path is made absolute, relative to ``base``."""
    if not Path(map_name).suffix:
        return map_name
    path = Path(map_name)
    return str(path if path.is_absolute() else (base / path).resolve())


def check_map(map_name: str, origin: str) -> None:
    """Load the map once so a missing or bad one is reported now, with ``origin``."""
    try:
        load_map(map_name)
    except OSError as error:
        raise ScenarioFileError(f"{origin}: map {map_name!r} cannot be read ({error.strerror or error})") from None
    except yaml.YAMLError as error:
        raise ScenarioFileError(f"{origin}: map {map_name!r} is not valid YAML: {error}") from None
    except pydantic.ValidationError as error:
        raise ScenarioFileError(f"{origin}: map {map_name!r} is not a valid map: {_problems(error)}") from None


def load_scenario_file(path: str | Path) -> Scenario:
    """The scenario of a YAML file, validated, its map checked; :class:`ScenarioFileError` if not."""
    path = Path(path)
    data = _read_yaml(path, "scenario")
    try:
        scenario = Scenario.model_validate(data)
    except pydantic.ValidationError as error:
        raise ScenarioFileError(f"scenario file {path}: {_problems(error)}") from None
    scenario = scenario.model_copy(update={"map_name": _resolve_map(scenario.map_name, path.parent)})
    check_map(scenario.map_name, f"scenario file {path}")
    return scenario


def with_map_file(scenario: Scenario, map_file: str | Path) -> Scenario:
    """``scenario`` in the world of ``map_file`` (checked now)."""
    path = Path(map_file).resolve()
    check_map(str(path), "map file")
    return scenario.model_copy(update={"map_name": str(path)})


class _Catalogue(Mapping[str, Scenario]):
    """The named scenarios of ``SCENARIO_DIR`` in one suite (or all), read on first use."""

    def __init__(self, suite: str | None) -> None:
        self._suite = suite
        self._loaded: dict[str, Scenario] | None = None

    def _all(self) -> dict[str, Scenario]:
        if self._loaded is None:
            every = [load_scenario_file(p) for p in sorted(SCENARIO_DIR.glob("*.yaml"))]
            for scenario, path in zip(every, sorted(SCENARIO_DIR.glob("*.yaml")), strict=True):
                if scenario.name != path.stem:
                    raise ScenarioFileError(f"scenario file {path}: name {scenario.name!r} is not the file's stem")
            order = {name: i for i, name in enumerate(PAPER_ORDER)}
            every.sort(key=lambda s: (order.get(s.name, len(order)), s.name))
            self._loaded = {s.name: s for s in every if self._suite is None or s.suite == self._suite}
        return self._loaded

    def __getitem__(self, name: str) -> Scenario:
        return self._all()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._all())

    def __len__(self) -> int:
        return len(self._all())


PAPER_ORDER = ("turn_and_fast", "short_disappearance", "long_disappearance", "distractor", "indoor_route")
"""The paper's order (Figs. 8-13), which ``./run demo`` follows; other scenarios come after, by name."""
SCENARIOS: Mapping[str, Scenario] = _Catalogue("paper")
"""The paper's scenarios (``./run demo`` runs them all)."""
EXTRA_SCENARIOS: Mapping[str, Scenario] = _Catalogue("extra")
"""Scenarios for tests beyond the paper's, run only by name."""
ALL_SCENARIOS: Mapping[str, Scenario] = _Catalogue(None)


def get_scenario(name: str) -> Scenario:
    try:
        return ALL_SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(ALL_SCENARIOS)}") from None


def resolve_scenario(name: str, scenario_file: Path | None = None, map_file: Path | None = None) -> Scenario:
    """What the simulator runs: the named scenario or ``scenario_file``, in ``map_file``'s world if given."""
    scenario = get_scenario(name) if scenario_file is None else load_scenario_file(scenario_file)
    return scenario if map_file is None else with_map_file(scenario, map_file)


def scenario_argument(text: str) -> Scenario:
    """A tool's positional argument: a scenario name, or a path to a scenario file (``.yaml``)."""
    if Path(text).suffix in (".yaml", ".yml"):
        return load_scenario_file(text)
    return get_scenario(text)
