"""Every command block of the README and docs/ is run by the docs test or says why not; no command
needs an activated venv (the rules: tests/docs/blocks.py)."""

from __future__ import annotations

from pathlib import Path

from tests.docs.blocks import documents, extract, indented_problems, inline_problems, problems

ROOT = Path(__file__).resolve().parents[2]


def test_every_command_block_is_marked_and_uses_run_or_the_venv() -> None:
    found = [issue for path in documents(ROOT) for block in extract(path) for issue in problems(block)]
    assert found == [], "\n".join(found)


def test_no_inline_command_needs_an_activated_venv_and_none_hides_in_an_indented_block() -> None:
    found = [issue for path in documents(ROOT) for issue in inline_problems(path) + indented_problems(path)]
    assert found == [], "\n".join(found)


def test_the_readme_runs_the_demo_then_replays_its_recording() -> None:
    """The README's first steps are run, in order: the replay names the file the demo writes."""
    run = [c for b in extract(ROOT / "README.md") if b.action == "fast" for c in b.commands()]
    assert run[0].startswith("./run demo")
    replay = next(c for c in run if c.startswith("./run up replay"))
    assert "recording=reports/turn_and_fast/recording.mcap" in replay


SAMPLE = """\
Intro.

<!-- run: fast --frames 3 -->
```bash
./run demo --scenario x   # a comment
.venv/bin/tracker --help \\
    --log-level DEBUG
```

```bash
python -m lab.thing
```

<!-- run: skip hw -->
```sh
humanfollow up robot
```

```
./run something in an output block
$ python -m lab.bench
```

Prose with `python -m deploy.dataflow --write-readme` and `.venv/bin/python -m ok`.

    .venv/bin/python -m lab.hidden
"""


def test_the_rules_catch_what_they_say(tmp_path: Path) -> None:
    path = tmp_path / "sample.md"
    path.write_text(SAMPLE)
    blocks = extract(path)
    assert [b.language for b in blocks] == ["bash", "bash", "sh", ""]
    first = blocks[0]
    assert first.commands() == ["./run demo --scenario x", ".venv/bin/tracker --help --log-level DEBUG"]
    assert first.runnable() == ["./run demo --scenario x --frames 3",
                                ".venv/bin/tracker --help --log-level DEBUG --frames 3"]
    assert problems(first) == []
    unmarked = problems(blocks[1])
    assert any("without <!-- run:" in p for p in unmarked) and any(".venv/bin/python" in p for p in unmarked)
    skipped = problems(blocks[2])
    assert any("needs its reason" in p for p in skipped) and any("write ./run up robot" in p for p in skipped)
    output = problems(blocks[3])
    assert any("untagged block holds the command" in p for p in output)
    assert any("python -m lab.bench" in p for p in output)
    assert inline_problems(path) == ["sample.md:24: `python -m deploy.dataflow --write-readme` needs an activated venv"]
    assert indented_problems(path) == ["sample.md:26: an indented command block: fence it (```bash) and mark it"]
