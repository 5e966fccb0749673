"""A command's settings dataclass as a command line, both ways.

Each field becomes an option `--field-name VALUE` (a bool: `--field-name/--no-field-name`; a
tuple: several values), or a positional argument where the field says
`metadata={"positional": True}`; `metadata={"choices": ...}` limits its values,
`metadata={"range": (low, high)}` bounds a number (`check_ranges` enforces it, and the help
shows it), `metadata={"const": value}` lets the option be given without a value, meaning that
value, and `metadata={"metavar": ...}` names the values in the help. The help of an
option is the docstring written under its field. `command_line` writes settings back as the
quoted command that reproduces them.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import itertools
import math
import numbers
import os
import shlex
import textwrap
import types
import typing
from typing import Any

THREADS = 1
"""The commands' default torch thread count: `skills.threads.DEFAULT_THREADS` (a test checks
they agree), written here so that `lab COMMAND --help` need not load torch to show it."""
MAX_ITERATIONS = 10**8
MAX_STEPS = 10**6
MAX_LAYOUTS = 10**5
MAX_SEED = 2**32 - 1
MAX_THREADS = 256
"""Upper bounds of the commands' counts: far beyond any real use, within what numpy, torch and
gymnasium take (seeds as numpy's legacy seeding does)."""


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity, where the system has one): the
    default number of worker processes of `lab sweep` and `lab study`."""
    affinity = getattr(os, "sched_getaffinity", None)
    return len(affinity(0)) if affinity else os.cpu_count() or 1


def check_port(flag: str, port: int) -> None:
    """ValueError unless `port` is a TCP port number."""
    if not 1 <= port <= 65535:
        raise ValueError(f"{flag} must be a port in 1..65535, got {port}")


def check_ranges(settings: Any) -> None:
    """ValueError for the first field outside its `range` (or of the wrong kind of number)."""
    hints = typing.get_type_hints(type(settings))
    for field in dataclasses.fields(settings):
        if "range" not in field.metadata:
            continue
        low, high = field.metadata["range"]
        value, kind = getattr(settings, field.name), hints[field.name]
        if value is None and isinstance(kind, types.UnionType) and type(None) in kind.__args__:
            continue  # an optional setting left unset
        whole = kind is int
        kind = "a whole number" if whole else "a number"
        ok = isinstance(value, numbers.Integral if whole else numbers.Real)
        if not ok or isinstance(value, bool) or not (math.isfinite(value) and low <= value <= high):
            raise ValueError(f"{flag(field.name)} must be {kind} in {low}..{high}, got {value!r}")


def field_docs(cls: type) -> dict[str, str]:
    """The docstring written under each field of a dataclass (and of the dataclasses it
    extends)."""
    docs = {}
    for part in reversed([c for c in cls.__mro__ if dataclasses.is_dataclass(c)]):
        body = ast.parse(textwrap.dedent(inspect.getsource(part))).body[0].body
        for node, after in itertools.pairwise(body):
            if (
                isinstance(node, ast.AnnAssign)
                and isinstance(node.target, ast.Name)
                and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)
            ):
                docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def flag(name: str) -> str:
    """The option of a field: `frames_every` -> `--frames-every`."""
    return "--" + name.replace("_", "-")


def add_settings(parser: argparse.ArgumentParser, cls: type) -> None:
    """Options for every field of the settings dataclass `cls`."""
    hints = typing.get_type_hints(cls)
    docs = field_docs(cls)
    for field in dataclasses.fields(cls):
        kind = hints[field.name]
        if isinstance(kind, types.UnionType):  # `float | None`: optional, no default value
            kind = next(arg for arg in typing.get_args(kind) if arg is not type(None))
        options: dict[str, Any] = {"default": field.default, "dest": field.name}
        shown = [] if field.default in (None, "", ()) else [f"default: {field.default}"]
        if "range" in field.metadata:
            shown.append("{} to {}".format(*field.metadata["range"]))
        options["help"] = docs.get(field.name, "") + (f" ({'; '.join(shown)})" if shown else "")
        for key in ("choices", "metavar"):
            if key in field.metadata:
                options[key] = field.metadata[key]
        if field.metadata.get("positional"):
            del options["dest"]
            options["metavar"] = field.name.upper()
            if typing.get_origin(kind) is tuple:
                options.update(nargs="*", type=typing.get_args(kind)[0])
            parser.add_argument(field.name, **options)
            continue
        if kind is bool:
            options["action"] = argparse.BooleanOptionalAction
        elif typing.get_origin(kind) is typing.Literal:
            options["choices"] = typing.get_args(kind)
            options["type"] = type(options["choices"][0])
        elif typing.get_origin(kind) is tuple:
            options.update(nargs="+", type=typing.get_args(kind)[0])
            if "choices" in options:
                options.setdefault("metavar", field.name.upper())
        else:
            options["type"] = kind
        if "const" in field.metadata:
            options.update(nargs="?", const=field.metadata["const"])
        parser.add_argument(flag(field.name), **options)


def command_line(command: str, settings: Any, leave_out: tuple[str, ...] = ()) -> str:
    """The quoted `lab COMMAND ...` that gives these settings (fields in `leave_out`, and
    those unset, left out)."""
    parts = ["lab", command]
    for field in dataclasses.fields(settings):
        value = getattr(settings, field.name)
        if field.name in leave_out or value is None or value == "":
            continue
        if field.metadata.get("positional"):
            parts += [str(v) for v in value] if isinstance(value, tuple) else [str(value)]
        elif isinstance(value, bool):
            parts.append(flag(field.name) if value else "--no-" + flag(field.name)[2:])
        elif isinstance(value, tuple):
            if value:
                parts += [flag(field.name), *map(str, value)]
        else:
            parts += [flag(field.name), str(value)]
    return shlex.join(parts)
