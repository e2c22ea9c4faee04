"""The declarations are the dataflow: profiles, the README table and what each node really does."""

from __future__ import annotations

import sys
import textwrap
import threading
from pathlib import Path

import pytest

from deploy.dataflow import README, discover, gaps, readme_table, table
from deploy.profiles import load_profiles
from shared.cli import model_flags
from shared.membus import MemoryBus
from shared.node import ANY_KEY, Node, UndeclaredKey, run_node
from tests.services.camera.fixtures import make_otb

NODES = discover()


def test_every_service_folder_declares_a_node_of_its_name() -> None:
    folders = {p.name for p in (README.parent / "services").iterdir() if (p / "__main__.py").is_file()}
    assert set(NODES) == folders


def test_every_input_of_every_launch_profile_has_a_publisher() -> None:
    profiles = load_profiles()
    assert profiles.profiles, "no profiles to check"
    assert [gap for name, profile in profiles.profiles.items() for gap in gaps(name, profile, NODES)] == []


def test_a_profile_without_the_publisher_of_an_input_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "profiles.yaml"
    path.write_text("profiles:\n  broken:\n    description: motion without a tracker\n"
                    "    services:\n      motion: {}\n")
    (gap,) = gaps("broken", load_profiles(path).profiles["broken"], NODES)
    assert (gap.service, gap.topic) == ("motion", "tracks")


def test_the_readme_table_is_the_generated_one() -> None:
    assert readme_table(README.read_text()) == table(NODES), "run: python -m deploy.dataflow --write-readme"


def test_every_settings_field_has_a_flag_and_an_environment_variable() -> None:
    for node in NODES.values():
        parser, flags = node.parser()
        text = parser.format_help()
        for flag in model_flags(node.settings, node.env_prefix):
            assert flag.env in " ".join(text.split()), f"{node.name}: {flag.env} not in --help"
        assert len({f.env for f in flags}) == len(flags), f"{node.name}: two fields share a variable"


def _run_briefly(node: Node, argv: list[str], seconds: float) -> tuple[set[str], list[BaseException]]:
    """Run ``node`` on a MemoryBus for ``seconds``; the keys it published and what it raised."""
    bus = MemoryBus("flow")
    published: set[str] = set()
    tap = bus.subscribe_raw("humanfollow/flow/**", lambda key, _payload, _kind: published.add(key))
    stop, errors = threading.Event(), []

    def target() -> None:
        try:
            run_node(node, argv, bus=bus, stop=stop, env={})
        except BaseException as error:  # noqa: BLE001 - reported by the test
            errors.append(error)

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(seconds)
    stop.set()
    thread.join(30)
    tap.close()
    assert not thread.is_alive(), f"{node.name} did not stop"
    return published, errors


@pytest.mark.parametrize("name,argv", [
    ("motion", []), ("pose", []), ("monitor", ["--period-s", "0.2"]), ("tracker", []),
    ("recorder", ["--out", "{tmp}/rec.mcap"]), ("camera", ["--source", "otb:{tmp}/Seq", "--rate", "0"]),
    ("sim", ["--fast", "--duration-s", "0.3", "--open-loop"]),
])
def test_a_node_publishes_only_what_it_declares(name: str, argv: list[str], tmp_path: Path) -> None:
    make_otb(tmp_path / "Seq", frames=5)
    node = NODES[name]
    published, errors = _run_briefly(node, [a.format(tmp=tmp_path) for a in argv], 2.0)
    assert errors == [] or all(isinstance(e, SystemExit) and e.code in (0, None) for e in errors), errors
    declared = node.declared_keys(MemoryBus("flow").keys)[1]
    health = f"humanfollow/flow/{name}/health"
    assert health in published, f"{name} published no health"
    if ANY_KEY not in node.outputs:
        assert published - {health} <= declared


def test_using_an_undeclared_key_fails_at_once() -> None:
    from pydantic import BaseModel

    class Nothing(BaseModel):
        pass

    def sneaky(rt, _settings) -> None:
        rt.bus.publisher(rt.keys.cmd_vel)

    node = Node(name="sneaky", summary="publishes what it does not declare", settings=Nothing, run=sneaky)
    _, errors = _run_briefly(node, [], 0.5)
    assert len(errors) == 1 and isinstance(errors[0], UndeclaredKey) and "motion/cmd_vel" in str(errors[0])


TOY = '''
"""``echo``: a toy service: every track comes back as a target pose at the origin."""

from pydantic import BaseModel, ConfigDict, Field

from shared.node import Input, Node, run_node
from shared.schemas import TargetPose


class EchoSettings(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    frame_id: str = Field(default="map", description="frame of the echoed pose")


def _run(rt, settings):
    with rt.bus.queue(rt.keys.tracks) as tracks, rt.bus.publisher(rt.keys.target_pose) as out:
        while not rt.stopping.is_set():
            track = tracks.get(timeout=0.05)
            if track is not None:
                rt.counters.frames_in += 1
                out.put(TargetPose(stamp_ns=track.stamp_ns, seq=track.seq, frame_id=settings.frame_id,
                                   frame_seq=track.frame_seq, robot_x=1.0, robot_y=0.0, map_x=0.0, map_y=0.0,
                                   pl=track.pl))


NODE = Node(name="echo", summary="Echo tracks as target poses.", settings=EchoSettings, run=_run,
            inputs=(Input("tracks"),), outputs=("target_pose",))


def main(argv=None):
    return run_node(NODE, argv)
'''


def test_a_new_service_is_one_folder_one_declaration_one_profile_entry(tmp_path: Path, monkeypatch) -> None:
    package = tmp_path / "toys"
    (package / "echo").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "echo" / "__init__.py").write_text("")
    (package / "echo" / "__main__.py").write_text(textwrap.dedent(TOY))
    monkeypatch.syspath_prepend(str(tmp_path))
    toys = discover(package, "toys")
    assert list(toys) == ["echo"]
    echo = toys["echo"]
    assert "HF_ECHO_FRAME_ID" in " ".join(echo.parser()[0].format_help().split())

    profiles = tmp_path / "profiles.yaml"
    profiles.write_text("profiles:\n  toy:\n    description: the toy after the tracker\n    services:\n"
                        "      camera: {}\n      tracker: {}\n      reid: {}\n      echo: {module: toys.echo}\n")
    assert gaps("toy", load_profiles(profiles).profiles["toy"], {**NODES, **toys}) == []
    assert "| `echo` | `tracker/track` *queue* | `pose/target` |" in table({**NODES, **toys})
    published, errors = _run_briefly(echo, ["--frame-id", "odom"], 0.3)
    assert errors == [] and "humanfollow/flow/echo/health" in published
    sys.modules.pop("toys.echo.__main__", None)


def test_the_dataflow_command_checks_the_readme() -> None:
    from deploy.dataflow import main

    assert main(["--check-readme"]) == 0
