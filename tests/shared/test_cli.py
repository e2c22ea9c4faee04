"""Flags and HF_* variables generated from a settings model (shared.cli)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Literal

import pytest
from pydantic import BaseModel, ConfigDict, Field

from shared.cli import SettingsError, add_model_arguments, model_from_args


class Inner(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    gain: float = Field(default=2.0, gt=0, description="how strong")
    enabled: bool = Field(default=True, description="on or off")


class Outer(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    files: tuple[Path, ...] = Field(default=(), description="inputs", json_schema_extra={"cli": "positional"})
    rate_hz: float = Field(default=10.0, ge=1, le=100, description="how often")
    pacing: Literal["realtime", "fast", "lockstep"] = Field(default="realtime", description="clock",
                                                           json_schema_extra={"cli": "choice-flags"})
    box: tuple[float, float, float, float] | None = Field(default=None, description="x,y,w,h")
    path: Path = Field(default=Path("out.mcap"), description="where", json_schema_extra={"cli_name": "out"})
    inner: Inner = Field(default_factory=Inner, description="nested, prefixed")
    flat: Inner = Field(default=Inner(gain=3.0), description="nested, flattened",
                        json_schema_extra={"cli": "flatten"})


def parse(argv: list[str], env: dict[str, str] | None = None) -> Outer:
    parser = argparse.ArgumentParser(prog="toy")
    flags = add_model_arguments(parser, Outer, "HF_TOY")
    return model_from_args(Outer, flags, parser.parse_args(argv), env or {})


def test_defaults_come_from_the_model() -> None:
    assert parse([]) == Outer()


def test_a_flag_beats_the_variable_which_beats_the_default() -> None:
    assert parse([], {"HF_TOY_RATE_HZ": "20"}).rate_hz == 20.0
    assert parse(["--rate-hz", "30"], {"HF_TOY_RATE_HZ": "20"}).rate_hz == 30.0


def test_nested_models_are_prefixed_or_flattened_and_keep_their_other_defaults() -> None:
    settings = parse(["--inner-gain", "5", "--no-enabled"], {"HF_TOY_INNER_ENABLED": "0"})
    assert settings.inner == Inner(gain=5.0, enabled=False)
    assert settings.flat == Inner(gain=3.0, enabled=False)


def test_sequences_choices_names_and_positionals() -> None:
    settings = parse(["a.mcap", "b.mcap", "--box", "1,2,3,4", "--pacing", "fast", "--lockstep", "--out", "x.mcap"])
    assert settings.files == (Path("a.mcap"), Path("b.mcap"))
    assert settings.box == (1.0, 2.0, 3.0, 4.0)
    assert settings.pacing == "lockstep"  # the last pacing flag wins
    assert settings.path == Path("x.mcap")
    assert parse([], {"HF_TOY_BOX": "5,6,7,8", "HF_TOY_OUT": "y.mcap"}).box == (5.0, 6.0, 7.0, 8.0)


def test_a_bad_value_names_its_flag_and_variable() -> None:
    with pytest.raises(SettingsError, match=r"--rate-hz / HF_TOY_RATE_HZ"):
        parse(["--rate-hz", "0.5"])
    with pytest.raises(SettingsError, match=r"--inner-gain / HF_TOY_INNER_GAIN"):
        parse([], {"HF_TOY_INNER_GAIN": "fast"})


def test_help_shows_description_bounds_default_and_variable() -> None:
    parser = argparse.ArgumentParser(prog="toy")
    add_model_arguments(parser, Outer, "HF_TOY")
    text = " ".join(parser.format_help().split())
    assert "how often [>= 1, <= 100] (default 10.0, env HF_TOY_RATE_HZ)" in text
