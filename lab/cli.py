"""The `lab` command line: one entry point, a subcommand per job, each with --help.

Each subcommand's settings are a dataclass with a one-line docstring per field; its fields
become the subcommand's options (`--field-name VALUE`), or positional arguments where the field
says `metadata={"positional": True}`. A mistake on the command line, or a
setting the job refuses, prints one line naming the value and what is allowed, and exits 2
(with LAB_DEBUG=1 in the environment, a refused setting shows its traceback instead).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import itertools
import os
import sys
import textwrap
import types
import typing
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

from lab import demo, gui, replay, report, run, sweep, train

COMMANDS: dict[str, tuple[type, Callable[[Any], None]]] = {
    "run": (run.RunCommand, run.run),
    "sweep": (sweep.SweepCommand, sweep.sweep),
    "replay": (replay.ReplayCommand, replay.replay),
    "report": (report.ReportCommand, report.report),
    "train": (train.TrainCommand, train.train),
    "demo": (demo.DemoSettings, demo.demo),
    "gui": (gui.GuiCommand, gui.gui),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        fail(f"{self.prog}: {message}")


def fail(message: str) -> NoReturn:
    """Print one line to stderr and exit 2."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def field_docs(cls: type) -> dict[str, str]:
    """The docstring written under each field of a dataclass."""
    body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0].body
    docs = {}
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


def add_settings(parser: argparse.ArgumentParser, cls: type) -> None:
    """Options for every field of the settings dataclass `cls`."""
    hints = typing.get_type_hints(cls)
    docs = field_docs(cls)
    for field in dataclasses.fields(cls):
        kind, flag = hints[field.name], "--" + field.name.replace("_", "-")
        if isinstance(kind, types.UnionType):  # `float | None`: optional, no default value
            kind = next(arg for arg in typing.get_args(kind) if arg is not type(None))
        options: dict[str, Any] = {"default": field.default, "dest": field.name}
        shown = "" if field.default in (None, "") else f" (default: {field.default})"
        options["help"] = f"{docs.get(field.name, '')}{shown}"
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
        else:
            options["type"] = kind
        parser.add_argument(flag, **options)


def parser() -> argparse.ArgumentParser:
    """The whole command line."""
    top = _Parser(
        prog="lab",
        description="The composition lab: entropy-regularised skills composed by Eq. 9, "
        "their weights learned by bandits, every run recorded for Rerun.",
    )
    commands = top.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    commands.required = True
    for name, (settings, job) in COMMANDS.items():
        summary = (job.__doc__ or "").splitlines()[0]
        add_settings(commands.add_parser(name, help=summary, description=summary), settings)
    return top


def main(argv: Sequence[str] | None = None) -> None:
    """Run `lab COMMAND [OPTIONS]`."""
    args = vars(parser().parse_args(argv))
    settings, job = COMMANDS[args.pop("command")]
    try:
        job(settings(**{key: tuple(v) if isinstance(v, list) else v for key, v in args.items()}))
    except (ValueError, FileNotFoundError, RuntimeError) as error:
        if os.environ.get("LAB_DEBUG"):
            raise
        fail(str(error))
