"""Command lines built from frozen parameter dataclasses (CleanRL's habit).

Each field of a parameter dataclass becomes an option ``--field-name`` with the
field's default and the first line of its docstring (``field(metadata={"help": ...})``)
as help. Booleans become ``--flag / --no-flag``.
"""
from __future__ import annotations

import argparse
import dataclasses
import typing
from typing import Any, TypeVar

T = TypeVar("T")


def _option(prefix: str, name: str) -> str:
    return "--" + (prefix + name).replace("_", "-")


def add_dataclass_arguments(
    parser: argparse.ArgumentParser, cls: type, prefix: str = "", skip: tuple[str, ...] = ()
) -> None:
    """Add one option per field of the dataclass ``cls`` to ``parser`` (defaults from ``cls``)."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip or not f.init:
            continue
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else None  # type: ignore[misc]
        )
        tp = hints.get(f.name, str)
        help_text = f.metadata.get("help", "")
        dest = prefix + f.name
        if tp is bool:
            parser.add_argument(
                _option(prefix, f.name), dest=dest, default=default,
                action=argparse.BooleanOptionalAction, help=help_text,
            )
            continue
        origin = typing.get_origin(tp)
        args = typing.get_args(tp)
        if origin is typing.Union or str(origin) == "types.UnionType":
            non_none = [a for a in args if a is not type(None)]
            tp = non_none[0] if non_none else str
            origin = typing.get_origin(tp)
            args = typing.get_args(tp)
        if origin is tuple:
            elem = args[0] if args else float
            parser.add_argument(
                _option(prefix, f.name), dest=dest, default=default, type=elem, nargs="+",
                help=f"{help_text} (default: {default})",
            )
            continue
        conv = tp if tp in (int, float, str) else str
        parser.add_argument(
            _option(prefix, f.name), dest=dest, default=default, type=conv,
            help=f"{help_text} (default: {default})",
        )


def dataclass_from_args(cls: type[T], args: argparse.Namespace, prefix: str = "", **overrides: Any) -> T:
    """Build ``cls`` from the options that :func:`add_dataclass_arguments` added."""
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if not f.init:
            continue
        key = prefix + f.name
        if hasattr(args, key):
            value = getattr(args, key)
            if isinstance(value, list):
                value = tuple(value)
            kwargs[f.name] = value
    kwargs.update(overrides)
    return cls(**kwargs)
