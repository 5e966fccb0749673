"""The `lab` command line: one entry point, a subcommand per job, each with --help.

A subcommand's module (`lab.commands.<name>`) is imported only when it is dispatched, so
`lab --help` answers at once. Its settings dataclass (`<Name>Settings`) becomes its options (see
`lab.commands.settings`); its `main(settings)` does the job, and its `epilog()`, if it has one,
ends its --help. A mistake on the command line, or
a setting the job refuses, or a file it cannot write, prints one line naming the value and what
is allowed, and exits 2 (with LAB_DEBUG=1 in the environment, its traceback instead); Ctrl-C
exits 130 with one line.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import importlib
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

import lab
from lab.commands.settings import add_settings

COMMANDS = {
    "run": "Algorithm 1 with one bandit: a recording and a summary",
    "sweep": "the paper's grid (Table 1) x seeds, batched; resumes where it stopped",
    "train": "learn a skill from pixels with soft DQN and add it to a library",
    "gui": "the live web GUI: compose the skills by hand, watch the agent, run bandits",
    "replay": "open a recording in the Rerun viewer",
    "report": "figures and a table from run recordings (.rrd), offline",
    "study": "the exact map of when weighted composition pays off: tau x dv x policy x rule",
    "demo": "a layout and the composed oracle agent's choices for a few weights",
}
"""Each subcommand and its one-line summary, in the order `lab --help` lists them."""


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Help as usual, but an epilog keeps its own line breaks."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        fail(f"{self.prog}: {message}")


def fail(message: str) -> NoReturn:
    """Print one line to stderr and exit 2."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def settings_class(name: str, module: object) -> type:
    return getattr(module, f"{name.capitalize()}Settings")


def fixed_mmap_threshold(threshold: int = 1 << 20) -> None:
    """Serve allocations of `threshold` bytes and more by mmap, returned to the system when
    freed. glibc raises its threshold after each large free, after which torch's buffers of
    a batch (tens of MB) come from the heap and fragment it: the start-up's peak memory then
    varied between 0.35 and 0.8 GB from run to run. Elsewhere than glibc, nothing changes."""
    M_MMAP_THRESHOLD = -3
    try:
        ctypes.CDLL(ctypes.util.find_library("c")).mallopt(M_MMAP_THRESHOLD, threshold)
    except (OSError, AttributeError, TypeError):
        pass


def main(argv: Sequence[str] | None = None) -> None:
    """Run `lab COMMAND [OPTIONS]`."""
    fixed_mmap_threshold()
    argv = list(sys.argv[1:] if argv is None else argv)
    top = _Parser(
        prog="lab",
        description="The composition lab: entropy-regularised skills composed by Eq. 9, "
        "their weights learned by bandits, every run recorded for Rerun.",
    )
    top.add_argument("--version", action="version", version=f"lab {lab.__version__}")
    commands = top.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    commands.required = True
    chosen = next((arg for arg in argv if not arg.startswith("-")), None)
    for name, summary in COMMANDS.items():
        sub = commands.add_parser(
            name, help=summary, description=summary, formatter_class=_Formatter
        )
        if name == chosen:
            module = importlib.import_module(f"lab.commands.{name}")
            add_settings(sub, settings_class(name, module))
            sub.epilog = getattr(module, "epilog", lambda: None)()
    args = vars(top.parse_args(argv))
    name = args.pop("command")
    try:
        module = importlib.import_module(f"lab.commands.{name}")
        settings = settings_class(name, module)(
            **{key: tuple(v) if isinstance(v, list) else v for key, v in args.items()}
        )
        module.main(settings)
    except KeyboardInterrupt:
        print(f"lab {name}: stopped by Ctrl-C", file=sys.stderr)
        raise SystemExit(130) from None
    except (ValueError, RuntimeError, OSError) as error:
        if os.environ.get("LAB_DEBUG"):
            raise
        fail(one_line(error))


def one_line(error: Exception) -> str:
    """An error's message on one line; a file-system error as `PATH: what went wrong`."""
    if isinstance(error, OSError) and error.filename is not None and error.strerror:
        return f"{error.filename}: {error.strerror}"
    return " ".join(str(error).split())
