"""Gallery diversity, matching and crash-safe persistence."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from services.reid.gallery import (
    Gallery,
    GalleryError,
    add_diverse,
    load_gallery,
    save_gallery,
)

SHA = "a" * 64


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    vectors = rng.normal(size=(n, 128)).astype(np.float32)
    return vectors / np.linalg.norm(vectors, axis=1, keepdims=True)


def test_round_trip_keeps_everything(tmp_path: Path) -> None:
    gallery = Gallery("p1", _unit(np.random.default_rng(0), 5), SHA, created_ns=123)
    save_gallery(gallery, tmp_path / "sub" / "g.npz")
    loaded = load_gallery(tmp_path / "sub" / "g.npz", SHA)
    assert (loaded.person_id, loaded.created_ns, len(loaded)) == ("p1", 123, 5)
    np.testing.assert_array_equal(loaded.embeddings, gallery.embeddings)
    assert not [p for p in (tmp_path / "sub").iterdir() if p.suffix == ".tmp"]


def test_another_model_is_refused(tmp_path: Path) -> None:
    save_gallery(Gallery("p1", _unit(np.random.default_rng(0), 2), SHA), tmp_path / "g.npz")
    with pytest.raises(GalleryError, match="re-enrol"):
        load_gallery(tmp_path / "g.npz", "b" * 64)


@pytest.mark.parametrize("content", [b"", b"garbage" * 10, b"PK\x03\x04truncated"])
def test_corrupt_files_give_gallery_errors(tmp_path: Path, content: bytes) -> None:
    (tmp_path / "g.npz").write_bytes(content)
    with pytest.raises(GalleryError, match="cannot read gallery"):
        load_gallery(tmp_path / "g.npz", SHA)


def test_bad_embeddings_are_refused() -> None:
    with pytest.raises(GalleryError):
        Gallery("p", np.zeros((2, 128), np.float32), SHA)
    with pytest.raises(GalleryError):
        Gallery("p", np.ones((2, 64), np.float32), SHA)
    with pytest.raises(GalleryError):
        Gallery("p", np.full((1, 128), np.nan, np.float32), SHA)


def test_similarity_is_the_best_member() -> None:
    members = _unit(np.random.default_rng(1), 3)
    gallery = Gallery("p", members, SHA)
    assert gallery.similarity(members[1]) == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(gallery.similarities(members), 1.0, atol=1e-6)


def test_add_diverse_skips_near_copies_and_replaces_the_most_redundant() -> None:
    rng = np.random.default_rng(2)
    base = _unit(rng, 3)
    members: list[np.ndarray] = []
    for vector in base:
        assert add_diverse(members, vector, capacity=3, redundant_similarity=0.95)
    near_copy = base[0] + 0.01 * _unit(rng, 1)[0]
    assert not add_diverse(members, near_copy / np.linalg.norm(near_copy), 3, 0.95)
    # make members 0 and 1 similar: a fresh direction should replace one of them
    blend = base[0] + 0.9 * base[1]
    members[1] = blend / np.linalg.norm(blend)
    fresh = _unit(rng, 1)[0]
    assert add_diverse(members, fresh, 3, 0.95)
    assert len(members) == 3 and any(np.array_equal(m, fresh) for m in members)
    assert any(np.array_equal(m, base[2]) for m in members)


WRITER = """
import sys, numpy as np
from services.reid.gallery import Gallery, save_gallery
path = sys.argv[1]
rng = np.random.default_rng(0)
i = 0
print("ready", flush=True)
while True:
    n = 1 + i % 8
    v = rng.normal(size=(n, 128)).astype(np.float32)
    save_gallery(Gallery(f"gen{i}", v, "a" * 64, created_ns=i), path)
    i += 1
"""


def test_a_writer_killed_mid_save_leaves_a_valid_gallery(tmp_path: Path) -> None:
    path = tmp_path / "g.npz"
    rng = np.random.default_rng(5)
    names = set()
    for _ in range(6):
        writer = subprocess.Popen([sys.executable, "-c", WRITER, str(path)],
                                  stdout=subprocess.PIPE, cwd=Path(__file__).resolve().parents[3])
        assert writer.stdout is not None and writer.stdout.readline().strip() == b"ready"
        time.sleep(float(rng.uniform(0.05, 0.3)))
        os.kill(writer.pid, signal.SIGKILL)
        writer.wait(timeout=5)
        gallery = load_gallery(path, SHA)  # never torn: the old or the new file
        assert gallery.person_id.startswith("gen") and len(gallery) == 1 + gallery.created_ns % 8
        names.add(gallery.person_id)
    assert len(names) >= 2  # each writer really overwrote the file


def test_cli_export_and_import_round_trip(tmp_path: Path) -> None:
    from services.reid.__main__ import main
    from services.reid.models import locate_models

    sha = locate_models().recognizer_sha256
    stored = tmp_path / "stored.npz"
    save_gallery(Gallery("p7", _unit(np.random.default_rng(7), 4), sha), stored)
    exported = tmp_path / "out" / "p7.npz"
    assert main(["export-gallery", str(exported), "--gallery", str(stored)]) == 0
    imported = tmp_path / "robot2" / "gallery.npz"
    assert main(["import-gallery", str(exported), "--gallery", str(imported)]) == 0
    np.testing.assert_array_equal(load_gallery(imported, sha).embeddings,
                                  load_gallery(stored, sha).embeddings)
    (tmp_path / "bad.npz").write_bytes(b"junk")
    assert main(["import-gallery", str(tmp_path / "bad.npz"), "--gallery", str(imported)]) == 1
    assert load_gallery(imported, sha).person_id == "p7"  # a failed import changes nothing
    assert oct(imported.stat().st_mode & 0o777) == "0o600"  # biometric data: owner only
