"""The enrolled person's face gallery: diverse embeddings, matching, atomic persistence.

On disk a gallery is an ``.npz`` file (``embeddings`` N x 128 float32, plus ``person_id``,
``created_ns``, ``recognizer_sha256`` and ``format_version``; optionally the body's looks,
``body_looks`` N x 104 float32 with ``body_anchors`` and ``body_risk``, see
``services.reid.bodymatch``; a file without them is a face-only gallery). Saving writes a temporary file in
the same folder, fsyncs it, ``os.replace``-s it over the old file and fsyncs the folder, so a
crash or SIGKILL at any moment leaves either the old or the new gallery, never a torn one.
The same file format is used for export and import.
"""

from __future__ import annotations

import io
import os
import tempfile
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from services.reid.body import VECTOR_SIZE as BODY_VECTOR_SIZE
from services.reid.body import BodySettings
from services.reid.bodymatch import BodyGallery, MatchSettings
from services.reid.faces import EMBEDDING_DIM

FORMAT_VERSION = 1
MAX_FILE_BYTES = 16 * 1024 * 1024
"""Refuse to parse gallery files larger than this (a gallery is a few kB)."""


class GalleryError(RuntimeError):
    """A gallery file is unreadable, malformed, or from another embedding model."""


def _normalised(embeddings: np.ndarray) -> np.ndarray:
    array = np.asarray(embeddings, dtype=np.float32)
    if array.ndim != 2 or array.shape[1] != EMBEDDING_DIM or array.shape[0] == 0:
        raise GalleryError(f"embeddings must be N x {EMBEDDING_DIM} with N >= 1, got {array.shape}")
    norms = np.linalg.norm(array, axis=1, keepdims=True)
    if not np.all(np.isfinite(array)) or np.any(norms == 0):
        raise GalleryError("embeddings contain NaN/inf or zero vectors")
    return np.ascontiguousarray(array / norms, dtype=np.float32)


@dataclass(frozen=True)
class Gallery:
    """An immutable set of L2-normalised embeddings of one person."""

    person_id: str
    embeddings: np.ndarray
    recognizer_sha256: str
    created_ns: int = 0
    body_looks: np.ndarray | None = None
    """The body gallery's looks (``services.reid.bodymatch.BodyGallery.arrays``), None = none."""
    body_anchors: int = 0
    body_risk: float = 0.0
    body_embeddings: np.ndarray | None = None
    """The looks' learned embeddings (N x D, NaN rows for looks without), None = none (descriptor only)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "embeddings", _normalised(self.embeddings))
        self.embeddings.setflags(write=False)
        if self.body_looks is not None:
            looks = np.asarray(self.body_looks, dtype=np.float32)
            if looks.ndim != 2 or looks.shape[1] != BODY_VECTOR_SIZE or not 0 <= self.body_anchors <= len(looks):
                raise GalleryError(f"body looks must be N x {BODY_VECTOR_SIZE} with at most N anchors, "
                                   f"got {looks.shape} and {self.body_anchors}")
            object.__setattr__(self, "body_looks", looks)
        if self.body_embeddings is not None:
            embedded = np.asarray(self.body_embeddings, dtype=np.float32)
            if self.body_looks is None or embedded.ndim != 2 or len(embedded) != len(self.body_looks):
                raise GalleryError(f"body embeddings must be one row per body look, got {embedded.shape}")
            object.__setattr__(self, "body_embeddings", embedded)

    def __len__(self) -> int:
        return int(self.embeddings.shape[0])

    def similarity(self, embedding: np.ndarray) -> float:
        """Best cosine similarity of ``embedding`` (unit vector) with any gallery member."""
        return float(np.max(self.embeddings @ np.asarray(embedding, dtype=np.float32)))

    def similarities(self, embeddings: np.ndarray) -> np.ndarray:
        """Best gallery similarity of each row of an N x 128 array."""
        return (np.asarray(embeddings, dtype=np.float32) @ self.embeddings.T).max(axis=1)

    def with_body(self, body: BodyGallery) -> Gallery:
        """This gallery with the body gallery's current looks (what is stored and published)."""
        looks, anchors, risk = body.arrays()
        return replace(self, body_looks=looks if len(looks) else None, body_anchors=anchors, body_risk=risk,
                       body_embeddings=body.embeddings() if len(looks) else None)

    def body_gallery(self, match: MatchSettings, look: BodySettings) -> BodyGallery | None:
        """The body gallery stored with this one, if it has one."""
        if self.body_looks is None:
            return None
        return BodyGallery.from_arrays(match, look, self.body_looks, self.body_anchors, self.body_risk,
                                       self.body_embeddings)


def add_diverse(members: list[np.ndarray], candidate: np.ndarray, capacity: int,
                redundant_similarity: float) -> bool:
    """Add ``candidate`` to ``members`` (in place) keeping the set as varied as possible.

    A candidate nearly identical to a member (cosine >= ``redundant_similarity``) is skipped.
    While there is room it is appended; when full, it replaces one member of the most similar
    pair if it is less similar to the rest than that pair is to each other, so the kept
    embeddings spread over the poses and expressions seen. Returns whether it was kept.
    """
    if not members:
        members.append(candidate)
        return True
    stack = np.stack(members)
    if float(np.max(stack @ candidate)) >= redundant_similarity:
        return False
    if len(members) < capacity:
        members.append(candidate)
        return True
    pairwise = stack @ stack.T
    np.fill_diagonal(pairwise, -np.inf)
    first, second = np.unravel_index(int(np.argmax(pairwise)), pairwise.shape)
    worst_pair = float(pairwise[first, second])
    # drop whichever of the pair is more similar to the others
    drop = first if pairwise[first].sum() > pairwise[second].sum() else second
    others = np.delete(stack, drop, axis=0)
    if float(np.max(others @ candidate)) < worst_pair:
        members[drop] = candidate
        return True
    return False


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return  # platforms without directory fds: the rename is still atomic
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def save_gallery(gallery: Gallery, path: Path) -> None:
    """Write ``gallery`` to ``path`` atomically (temp file + fsync + os.replace + dir fsync)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    arrays: dict[str, np.ndarray] = {
        "embeddings": gallery.embeddings,
        "person_id": np.array(gallery.person_id),
        "created_ns": np.array(gallery.created_ns, dtype=np.int64),
        "recognizer_sha256": np.array(gallery.recognizer_sha256),
        "format_version": np.array(FORMAT_VERSION, dtype=np.int64),
    }
    if gallery.body_looks is not None:
        arrays |= {"body_looks": gallery.body_looks, "body_anchors": np.array(gallery.body_anchors, dtype=np.int64),
                   "body_risk": np.array(gallery.body_risk, dtype=np.float64)}
    if gallery.body_embeddings is not None:
        arrays["body_embeddings"] = gallery.body_embeddings
    np.savez(buffer, **arrays)  # type: ignore[arg-type]  # numpy types allow_pickle among the kwargs
    fd, temp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(buffer.getvalue())
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temp_name, path)
    except BaseException:
        Path(temp_name).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def load_gallery(path: Path, expected_recognizer_sha256: str) -> Gallery:
    """Read a gallery file; :class:`GalleryError` if it is invalid or from another model."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise GalleryError(f"gallery {path} is {size} bytes, more than {MAX_FILE_BYTES}")
        with np.load(path, allow_pickle=False) as data:
            version = int(data["format_version"])
            if version != FORMAT_VERSION:
                raise GalleryError(f"gallery {path} has format {version}, expected {FORMAT_VERSION}")
            sha = str(data["recognizer_sha256"])
            if sha != expected_recognizer_sha256:
                raise GalleryError(
                    f"gallery {path} was made with recogniser {sha[:12]}..., not the loaded "
                    f"model {expected_recognizer_sha256[:12]}...: re-enrol the person"
                )
            has_body = "body_looks" in data.files
            return Gallery(
                person_id=str(data["person_id"]),
                embeddings=np.array(data["embeddings"]),
                recognizer_sha256=sha,
                created_ns=int(data["created_ns"]),
                body_looks=np.array(data["body_looks"]) if has_body else None,
                body_anchors=int(data["body_anchors"]) if has_body else 0,
                body_risk=float(data["body_risk"]) if has_body else 0.0,
                body_embeddings=np.array(data["body_embeddings"]) if has_body and "body_embeddings" in data.files
                else None,
            )
    except GalleryError:
        raise
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as error:
        raise GalleryError(f"cannot read gallery {path}: {error}") from error
