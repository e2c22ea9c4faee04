"""Model files are located in the installed wheel and refused when missing or altered."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from services.reid.models import (
    DETECTOR_FILE,
    PINNED_SHA256,
    RECOGNIZER_FILE,
    ModelFileError,
    default_model_dir,
    locate_models,
    sha256_of,
)


def test_installed_models_match_the_pinned_digests() -> None:
    files = locate_models()
    assert sha256_of(files.detector) == PINNED_SHA256[DETECTOR_FILE]
    assert sha256_of(files.recognizer) == PINNED_SHA256[RECOGNIZER_FILE]
    assert files.detector.parent == default_model_dir()


def _copy_models(target: Path) -> None:
    for name in (DETECTOR_FILE, RECOGNIZER_FILE):
        shutil.copyfile(default_model_dir() / name, target / name)


def test_a_changed_byte_gives_a_clear_checksum_error(tmp_path: Path) -> None:
    _copy_models(tmp_path)
    corrupt = tmp_path / RECOGNIZER_FILE
    data = bytearray(corrupt.read_bytes())
    data[len(data) // 2] ^= 0xFF
    corrupt.write_bytes(bytes(data))
    with pytest.raises(ModelFileError, match=r"SHA-256 [0-9a-f]{64}, expected .*reinstall"):
        locate_models(tmp_path)


def test_a_missing_file_gives_a_clear_error(tmp_path: Path) -> None:
    _copy_models(tmp_path)
    (tmp_path / DETECTOR_FILE).unlink()
    with pytest.raises(ModelFileError, match=f"{DETECTOR_FILE} not found"):
        locate_models(tmp_path)


def test_a_copied_model_folder_is_accepted(tmp_path: Path) -> None:
    _copy_models(tmp_path)
    assert locate_models(tmp_path).recognizer == tmp_path / RECOGNIZER_FILE


def test_the_service_exits_with_the_error_when_models_are_wrong(tmp_path: Path, capfd) -> None:
    from services.reid.__main__ import main

    _copy_models(tmp_path)
    (tmp_path / RECOGNIZER_FILE).write_bytes(b"not a model")
    assert main(["--model-dir", str(tmp_path), "--gallery", str(tmp_path / "g.npz")]) == 2
    assert "SHA-256" in capfd.readouterr().err
