"""The composition lab: the pixel game, its exact oracle, and the application around them.

Importing `lab` registers the gymnasium env `lab/Collect-v0` (single and batched):

    gymnasium.make("lab/Collect-v0", task="purple_circle", max_steps=1000)
    gymnasium.make_vec("lab/Collect-v0", num_envs=256, task="purple_circle")

The subpackages, imports pointing down this list only:

    lab.commands  each `lab` subcommand: its settings, its job, what it prints (`lab.cli`)
    lab.gui       the live viser page: session state, panels, the 3-D board, the server
    lab.report    the results table and the paper's figures, from runs or their recordings
    lab.loop      Algorithm 1: skill sources, preferences, the truth, `Runs`, sweeps
    lab.record    Rerun recordings: the writer and its blueprint, the reader, the viewer
    lab.oracle    exact soft value iteration, shortest paths, greedy play; skill evaluation
    lab.env       the game `lab/Collect-v0`: rules and picture, single and vector envs
"""

import functools
import os
import platform
from importlib import metadata
from pathlib import Path

from lab.env import ENV_ID

__version__ = "0.1.0"
__all__ = ["ENV_ID", "__version__", "versions", "write_atomically"]


@functools.cache
def versions() -> dict[str, str]:
    """The versions of the packages a run depends on (read once: parsing them is slow)."""
    found = {}
    for name in ("composition-lab", "numpy", "torch", "gymnasium", "rerun-sdk"):
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = "not installed"
    return {**found, "python": platform.python_version()}


def write_atomically(path: str | Path, text: str) -> None:
    """Write a text file whole or not at all: a kill mid-write leaves the previous file as it
    was (written to PATH.partial, then renamed over PATH)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    partial.write_text(text)
    os.replace(partial, path)
