"""Command-line flags and ``HF_*`` environment variables generated from a settings model.

A service declares its settings once, as a frozen pydantic model whose fields carry a default, a
``description`` and their bounds; this module turns every field into a flag and an environment
variable, so no field is re-typed by hand:

    field ``follow_distance_m`` of the node ``motion``  ->  ``--follow-distance-m``
                                                         and ``HF_MOTION_FOLLOW_DISTANCE_M``

A flag wins over the variable, the variable over the default; values are parsed by the model
itself (pydantic's lax mode: ``"1.5"`` is a float, ``"a,b"`` a tuple), so a bad value fails with
the model's own message. Booleans get ``--name`` / ``--no-name``. Sequences are comma separated.
A nested settings model contributes its fields under a prefix (its field name), or without one
when the field says ``json_schema_extra={"cli": "flatten"}``. A field says
``json_schema_extra={"cli": "positional"}`` to become a positional argument and
``{"cli_name": "out"}`` spells the flag and variable otherwise than the field (``--out`` for
``path``), ``{"cli": "hidden"}`` to stay out of the command line (a value only code or a file gives), and a
``Literal`` field says ``{"cli": "choice-flags"}`` to get a flag per value as well
(``--pacing lockstep`` or ``--lockstep``; the last one given wins, so a launcher can override a
profile's choice by appending).
"""

from __future__ import annotations

import argparse
import os
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, TypeVar, Union

import annotated_types
from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

B = TypeVar("B", bound=BaseModel)

_BOUNDS = ((annotated_types.Gt, "gt", ">"), (annotated_types.Ge, "ge", ">="),
           (annotated_types.Lt, "lt", "<"), (annotated_types.Le, "le", "<="))


@dataclass(frozen=True)
class FieldFlag:
    """One settings field on the command line: where it sits in the model and how it is spelled."""

    path: tuple[str, ...]     # field names from the top model down, e.g. ("controller", "rate_hz")
    dest: str                 # argparse destination
    flag: str                 # "--rate-hz", or the metavar of a positional
    env: str                  # "HF_MOTION_RATE_HZ"
    kind: Literal["value", "bool", "sequence"]
    positional: bool
    choice_flags: tuple[str, ...]  # a Literal field with {"cli": "choice-flags"}: --<value> per choice
    required: bool
    help: str


def _cli_extra(info: FieldInfo, what: str) -> str | None:
    extra = info.json_schema_extra
    value = extra.get(what) if isinstance(extra, dict) else None
    return value if isinstance(value, str) else None


def _strip_optional(annotation: Any) -> Any:
    origin = typing.get_origin(annotation)
    if origin in (Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return annotation


def _is_model(annotation: Any) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def _kind(annotation: Any) -> Literal["value", "bool", "sequence"]:
    annotation = _strip_optional(annotation)
    if annotation is bool:
        return "bool"
    if typing.get_origin(annotation) in (tuple, list, frozenset, set):
        return "sequence"
    return "value"


def _choices(annotation: Any) -> tuple[str, ...] | None:
    annotation = _strip_optional(annotation)
    if typing.get_origin(annotation) is Literal:
        return tuple(str(v) for v in typing.get_args(annotation))
    return None


def _bounds(info: FieldInfo) -> str:
    parts = []
    for meta in info.metadata:
        for kind, attr, sign in _BOUNDS:
            if isinstance(meta, kind):
                parts.append(f"{sign} {getattr(meta, attr)}")
    return f" [{', '.join(parts)}]" if parts else ""


def _default_text(info: FieldInfo, instance: BaseModel | None, name: str) -> str:
    if instance is not None:
        value = getattr(instance, name)
    elif info.default is not PydanticUndefined:
        value = info.default
    elif info.default_factory is not None:
        return ""
    else:
        return "required"
    if isinstance(value, tuple | list):
        value = ",".join(map(str, value)) if value else "none"
    elif isinstance(value, Path):
        value = str(value)
    return f"default {value}"


def _default_instance(info: FieldInfo) -> BaseModel | None:
    """The default of a nested-model field, when it has one."""
    if info.default is not PydanticUndefined and isinstance(info.default, BaseModel):
        return info.default
    if info.default_factory is not None:
        value = info.default_factory()  # type: ignore[call-arg]
        return value if isinstance(value, BaseModel) else None
    return None


def model_flags(model: type[BaseModel], env_prefix: str, *, prefix: tuple[str, ...] = (),
                path: tuple[str, ...] = (), instance: BaseModel | None = None) -> list[FieldFlag]:
    """Every field of ``model`` (nested models included) as a ``FieldFlag``.

    ``instance`` is the default value of a nested model (its fields' defaults are shown).
    """
    flags: list[FieldFlag] = []
    for name, info in model.model_fields.items():
        mode = _cli_extra(info, "cli")
        if mode == "hidden":
            continue
        annotation = _strip_optional(info.annotation)
        if _is_model(annotation):
            inner = prefix if mode == "flatten" else (*prefix, name)
            nested = getattr(instance, name) if instance is not None else _default_instance(info)
            flags.extend(model_flags(annotation, env_prefix, prefix=inner, path=(*path, name), instance=nested))
            continue
        words = (*prefix, _cli_extra(info, "cli_name") or name)
        dashed = "-".join(words).replace("_", "-")
        env = f"{env_prefix}_{'_'.join(words).upper()}"
        choices = _choices(annotation)
        text = (info.description or "").rstrip(".")
        one_of = f"one of {'|'.join(choices)}" if choices else ""
        detail = ", ".join(t for t in (_default_text(info, instance, name), one_of, f"env {env}") if t)
        flags.append(FieldFlag(
            path=(*path, name), dest="__".join((*path, name)),
            flag=dashed if mode == "positional" else f"--{dashed}",
            env=env, kind=_kind(annotation), positional=mode == "positional",
            choice_flags=choices if mode == "choice-flags" and choices else (),
            required=instance is None and info.is_required(),
            help=f"{text}{_bounds(info)} ({detail})".replace("%", "%%")))  # argparse formats help with %
    return flags


def add_model_arguments(parser: argparse.ArgumentParser, model: type[BaseModel], env_prefix: str,
                        title: str = "settings") -> list[FieldFlag]:
    """Add a flag per field of ``model`` to ``parser``; returns them for :func:`model_from_args`."""
    flags = model_flags(model, env_prefix)
    group = parser.add_argument_group(title, "each flag also reads the environment variable it names")
    for f in flags:
        if f.positional:
            many = f.kind == "sequence"
            group.add_argument(f.dest, metavar=f.flag.upper(), default=None, help=f.help,
                               nargs=("+" if f.required else "*") if many else (None if f.required else "?"))
        elif f.kind == "bool":
            group.add_argument(f.flag, dest=f.dest, action=argparse.BooleanOptionalAction, default=None,
                               help=f.help)
        else:
            group.add_argument(f.flag, dest=f.dest, default=None, metavar="VALUE", help=f.help)
        for choice in f.choice_flags:  # the last of these (or of the field's own flag) wins
            group.add_argument(f"--{choice}", dest=f.dest, action="store_const", const=choice,
                               help=f"same as {f.flag} {choice}")
    return flags


def _from_text(kind: str, text: str) -> object:
    if kind == "sequence":
        return [part.strip() for part in text.split(",") if part.strip()]
    if kind == "bool":
        return text.strip().lower() in ("1", "true", "yes", "on")
    return text


def model_from_args(model: type[B], flags: list[FieldFlag], args: argparse.Namespace,
                    env: Mapping[str, str] | None = None, **given: object) -> B:
    """The settings: flag, else environment variable, else the model's default.

    ``given`` sets top-level fields that code provides (e.g. from another flag group).
    Raises ``SettingsError`` with the model's message when a value does not validate.
    """
    env = os.environ if env is None else env
    values: dict[str, Any] = dict(given)
    for f in flags:
        raw = getattr(args, f.dest, None)
        if raw is None and f.env in env:
            raw = _from_text(f.kind, env[f.env])
        elif isinstance(raw, str) and f.kind == "sequence":
            raw = _from_text(f.kind, raw)
        elif isinstance(raw, list) and not raw:
            raw = None  # an optional positional list left empty: the default
        if raw is None:
            continue
        node, owner = values, model
        for part in f.path[:-1]:
            info = owner.model_fields[part]
            if part not in node:
                default = _default_instance(info)
                node[part] = default.model_dump() if default is not None else {}
            node, owner = node[part], _strip_optional(info.annotation)
        node[f.path[-1]] = raw
    try:
        return model.model_validate(values)
    except ValidationError as error:
        raise SettingsError(_explain(error, flags)) from None


class SettingsError(ValueError):
    """Settings that do not validate; the message names the flags and variables involved."""


def _explain(error: ValidationError, flags: list[FieldFlag]) -> str:
    by_path = {f.path: f for f in flags}
    lines = []
    for item in error.errors():
        loc = tuple(str(p) for p in item["loc"])
        flag = next((by_path[loc[:n]] for n in range(len(loc), 0, -1) if loc[:n] in by_path), None)
        if flag is None:  # a whole nested model is missing: name the required flags inside it
            inner = [f for f in flags if f.path[:len(loc)] == loc and f.required]
            where = ", ".join(f"{f.flag} / {f.env}" for f in inner) or ".".join(loc) or "settings"
        else:
            where = f"{flag.flag} / {flag.env}"
        lines.append(f"{where}: {item['msg']}")
    return "; ".join(lines)
