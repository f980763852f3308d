"""Command-line flags derived from a pydantic model: the options are declared once.

``add_model_flags`` adds one flag per field of a model (``PlanOptions``, ``TrainConfig``):
``--field-name``, its type, choices, help text (the field's description plus its default) and,
for a bool, ``--name``/``--no-name``. Every flag defaults to None, so a flag not given leaves
the declaration's own default in force; ``model_kwargs`` collects the given ones. Legacy flag
names stay as extra aliases (``aliases``).
"""

from __future__ import annotations

import argparse
import types
import typing
from collections.abc import Callable, Iterable
from typing import Any, Literal

from pydantic import BaseModel
from pydantic.fields import FieldInfo


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _unwrap(annotation: Any) -> Any:
    """The annotation without ``None`` (an optional option is optional on the CLI anyway)."""
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(args) == 1:
            return _unwrap(args[0])
    return annotation


def _help(f: FieldInfo, extra: str | None = None) -> str:
    text = extra or f.description or ""
    default = f.get_default(call_default_factory=True)
    if isinstance(default, tuple | list):
        default = " ".join(map(str, default)) or "none"
    if default is not None and not isinstance(default, bool):
        text += f" (default {default})"
    elif isinstance(default, bool):
        text += f" (default: {'on' if default else 'off'})"
    return text.replace("%", "%%")


def add_model_flags(
    parser: argparse.ArgumentParser,
    model: type[BaseModel],
    *,
    exclude: Iterable[str] = (),
    aliases: dict[str, list[tuple[str, dict]]] | None = None,
    names: dict[str, str] | None = None,
    parsers: dict[str, Callable[[str], Any]] | None = None,
    helps: dict[str, str] | None = None,
    metavars: dict[str, str] | None = None,
) -> list[str]:
    """Add a flag per field of ``model`` (except ``exclude``); returns the fields added.

    aliases: field -> [(flag, extra add_argument kwargs)] legacy flags on the same field;
    names: field -> flag (instead of ``--field-name``); parsers: field -> argparse ``type``
    for fields whose type a flag cannot spell (a pose file, a box); helps: field -> help
    text instead of the description; metavars: field -> metavar.
    """
    aliases, names, parsers = aliases or {}, names or {}, parsers or {}
    helps, metavars = helps or {}, metavars or {}
    added = []
    for name, f in model.model_fields.items():
        if name in exclude:
            continue
        flag = names.get(name, _flag(name))
        kw: dict[str, Any] = {"dest": name, "default": None, "help": _help(f, helps.get(name))}
        if name in metavars:
            kw["metavar"] = metavars[name]
        ann = _unwrap(f.annotation)
        origin = typing.get_origin(ann)
        if name in parsers:
            kw["type"] = parsers[name]
        elif ann is bool:
            kw["action"] = argparse.BooleanOptionalAction
        elif origin is Literal:
            kw["choices"] = list(typing.get_args(ann))
        elif origin in (list, tuple):
            item = _unwrap(typing.get_args(ann)[0]) if typing.get_args(ann) else str
            kw["nargs"] = "*" if origin is tuple else "+"
            kw["type"] = item if item in (int, float) else str
        elif ann in (int, float, str):
            kw["type"] = ann
        else:
            raise TypeError(f"no CLI form for option {name!r} ({f.annotation}); give a parser")
        parser.add_argument(flag, **kw)
        for alias, extra in aliases.get(name, []):
            parser.add_argument(alias, dest=name, default=None, **extra)
        added.append(name)
    return added


def model_kwargs(args: argparse.Namespace, fields: Iterable[str]) -> dict[str, Any]:
    """The options given on the command line (flags left out keep the model's defaults)."""
    return {name: getattr(args, name) for name in fields if getattr(args, name) is not None}
