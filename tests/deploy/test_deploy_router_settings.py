"""The router's settings: flags first, then the services' HF_LOG_LEVEL, then defaults."""

from __future__ import annotations

import pytest

from deploy.router import DEFAULT_CONFIG, parse_settings


def test_defaults_without_flags_or_environment() -> None:
    settings = parse_settings([], env={})
    assert (settings.config_file, settings.listen, settings.log_level) == (DEFAULT_CONFIG, (), "INFO")


def test_the_environment_sets_the_level_and_a_flag_overrides_it() -> None:
    assert parse_settings([], env={"HF_LOG_LEVEL": "debug"}).log_level == "DEBUG"
    assert parse_settings(["--log-level", "warning"], env={"HF_LOG_LEVEL": "debug"}).log_level == "WARNING"


def test_a_bad_level_in_the_environment_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        parse_settings([], env={"HF_LOG_LEVEL": "chatty"})
    assert exit_info.value.code == 2
    assert "HF_LOG_LEVEL" in capsys.readouterr().err
