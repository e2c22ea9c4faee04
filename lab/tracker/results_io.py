"""Reading tracker results back from a recording, and writing the experiments' JSONL dumps.

Two formats:

- MCAP, as written by ``services.recorder`` (either layout: Foxglove's schemas or the raw bus
  bytes), its schema name the message ``type`` (e.g. ``target_track``); read with the recorder's
  tolerant ``RecordingReader`` (a torn or damaged file still yields its readable messages).
- JSONL, written by :func:`write_jsonl` (the offline experiments): one ``model_dump_json`` a
  line, any message type, told apart by its ``type`` field.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TypeVar

from pydantic import ValidationError

from shared.codec import DecodeError
from shared.recording.mcapfile import RecordingReader
from shared.schemas import Message

log = logging.getLogger("humanfollow.tracker.recording")

M = TypeVar("M", bound=Message)


def write_jsonl(path: Path, messages: Iterable[Message]) -> int:
    """Write ``messages`` one JSON object a line; returns how many were written."""
    count = 0
    with path.open("w") as out:
        for message in messages:
            out.write(message.model_dump_json())
            out.write("\n")
            count += 1
    return count


def _from_mcap(path: Path, schema: type[M]) -> Iterator[M]:
    wanted = schema.model_fields["type"].default
    reader = RecordingReader(path)
    for recorded in reader:
        if recorded.schema_name != wanted:
            continue
        try:
            yield recorded.decode(schema)
        except DecodeError as error:
            log.error("skipping undecodable %s on %s: %s", wanted, recorded.key, error)
    for damage in reader.damage:
        log.warning("recording damaged: %s", damage)


def _from_jsonl(path: Path, schema: type[M]) -> Iterator[M]:
    wanted = schema.model_fields["type"].default
    with path.open() as lines:
        for number, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            try:
                if json.loads(line).get("type") != wanted:
                    continue
                yield schema.model_validate_json(line)
            except (ValueError, ValidationError, AttributeError) as error:
                log.error("%s:%d: not a valid %s: %s", path, number, wanted, error)


def read_messages(path: Path, schema: type[M]) -> list[M]:
    """Every message of ``schema`` in the recording (MCAP or JSONL, chosen by the suffix)."""
    if path.suffix == ".mcap":
        return list(_from_mcap(path, schema))
    if path.suffix in (".jsonl", ".ndjson"):
        return list(_from_jsonl(path, schema))
    raise ValueError(f"{path}: unknown recording format (expected .mcap or .jsonl)")
