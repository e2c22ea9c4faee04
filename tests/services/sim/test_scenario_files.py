"""Scenarios as files: the shipped ones load and mean what they say; a bad file is refused clearly."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from services.sim.scenarios import (
    ALL_SCENARIOS,
    SCENARIO_DIR,
    SCENARIOS,
    ScenarioFileError,
    get_scenario,
    load_scenario_file,
    resolve_scenario,
    scenario_argument,
)
from services.sim.service import SimServiceSettings
from services.sim.walking import Pause, Repeat, Turn, Walk, flatten
from services.sim.world import MAPS_DIR

CHECKOUT = Path(__file__).resolve().parents[3]


def _write(tmp_path: Path, data: object, name: str = "mine.yaml") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data), encoding="utf-8")
    return path


def _minimal() -> dict:
    return {"name": "mine", "description": "one person walks off", "map_name": "hall", "duration_s": 3.0,
            "robot_start": [1.0, -2.8, 0.0],
            "people": [{"person_id": "target", "is_target": True, "looks": {"face": "astronaut"},
                        "script": {"start": [3.0, -2.8], "start_yaw_deg": 180.0,
                                   "actions": [{"kind": "pause", "seconds": 1.0},
                                               {"kind": "walk", "to": [5.0, -2.8], "speed": 1.0}]}}]}


def test_the_shipped_files_are_the_named_scenarios() -> None:
    files = sorted(p.stem for p in SCENARIO_DIR.glob("*.yaml"))
    assert sorted(ALL_SCENARIOS) == files
    assert list(SCENARIOS) == ["turn_and_fast", "short_disappearance", "long_disappearance", "distractor",
                               "indoor_route"]
    assert all(s.suite == "paper" for s in SCENARIOS.values())
    assert get_scenario("face_to_face").suite == "extra"


def test_a_file_of_ones_own_loads_and_runs_by_flag(tmp_path: Path) -> None:
    path = _write(tmp_path, _minimal())
    scenario = load_scenario_file(path)
    assert scenario.name == "mine" and scenario.people[0].script.actions[1] == Walk(to=(5.0, -2.8), speed=1.0)
    settings = SimServiceSettings(scenario_file=path)   # the --scenario-file flag's field
    assert resolve_scenario(settings.scenario, settings.scenario_file, settings.map_file) == scenario
    assert scenario_argument(str(path)) == scenario and scenario_argument("distractor").name == "distractor"


def test_a_map_file_replaces_the_scenarios_map(tmp_path: Path) -> None:
    own_map = _write(tmp_path, (MAPS_DIR / "hall.yaml").read_text().replace("name: hall", "name: my_hall"),
                     "my_hall.yaml")
    scenario = resolve_scenario("turn_and_fast", None, own_map)
    assert scenario.map_name == str(own_map.resolve()) and scenario.people == get_scenario("turn_and_fast").people
    # a map given by a relative path in a scenario file is found next to the file
    data = _minimal() | {"map_name": "my_hall.yaml"}
    assert load_scenario_file(_write(tmp_path, data)).map_name == str(own_map.resolve())


def test_repeat_unrolls_in_order() -> None:
    sway = Repeat(times=2, actions=(Walk(to=(1.0, 0.0)), Repeat(times=2, actions=(Turn(yaw_deg=90.0),))))
    assert list(flatten((Pause(seconds=1.0), sway))) == [
        Pause(seconds=1.0), Walk(to=(1.0, 0.0)), Turn(yaw_deg=90.0), Turn(yaw_deg=90.0),
        Walk(to=(1.0, 0.0)), Turn(yaw_deg=90.0), Turn(yaw_deg=90.0)]
    assert len(list(flatten(get_scenario("face_to_face").people[0].script.actions))) == 1 + 40 * 6


@pytest.mark.parametrize(("mutate", "message"), [
    (lambda d: d.pop("duration_s"), r"duration_s: Field required"),
    (lambda d: d.update(duration_s=-1), r"duration_s: Input should be greater than 0"),
    (lambda d: d.update(durration_s=3), r"durration_s: Extra inputs are not permitted"),
    (lambda d: d["people"][0]["script"]["actions"].append({"kind": "jump"}), r"actions\.2: Input tag 'jump'"),
    (lambda d: d["people"][0]["script"]["actions"].append({"kind": "walk", "to": [1, 2, 3]}),
     r"actions\.2\.walk\.to: Tuple should have at most 2 items"),
    (lambda d: d["people"][0].update(is_target=False), r"exactly one person with is_target: true"),
    (lambda d: d["people"][0]["looks"].update(shirt={"pattern": "polka"}), r"looks\.shirt\.pattern"),
    (lambda d: d.update(map_name="nowhere"), r"map 'nowhere' cannot be read"),
])
def test_a_bad_file_is_refused_with_its_path_and_what_is_wrong(tmp_path: Path, mutate, message: str) -> None:
    data = _minimal()
    mutate(data)
    path = _write(tmp_path, data)
    with pytest.raises(ScenarioFileError, match=message) as caught:
        load_scenario_file(path)
    assert str(path) in str(caught.value)


@pytest.mark.parametrize(("text", "message"), [
    ("name: [unclosed\n", "not valid YAML"),
    ("- just\n- a list\n", "expected a mapping of fields at the top, got list"),
    (None, "cannot be read"),
])
def test_unreadable_files_are_refused(tmp_path: Path, text: str | None, message: str) -> None:
    path = tmp_path / "x.yaml" if text is None else _write(tmp_path, text)
    with pytest.raises(ScenarioFileError, match=message):
        load_scenario_file(path)


def test_a_bad_map_file_is_refused(tmp_path: Path) -> None:
    bad = _write(tmp_path, "name: bad\nwalls:\n  - {start: [0, 0], ende: [1, 0]}\n", "bad_map.yaml")
    with pytest.raises(ScenarioFileError, match=r"not a valid map: .*walls\.0\.ende: Extra inputs"):
        resolve_scenario("turn_and_fast", None, bad)


def test_the_service_refuses_a_bad_file_before_it_starts(tmp_path: Path) -> None:
    path = _write(tmp_path, _minimal() | {"duration_s": "long"})
    done = subprocess.run([sys.executable, "-m", "services.sim", "--scenario-file", str(path)], cwd=CHECKOUT,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode != 0
    assert f"sim: scenario file {path}: duration_s: Input should be a valid number" in done.stderr
