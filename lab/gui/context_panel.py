"""The Context panel's part of the session: a context x (drawn, a preset, or its leading
coordinates typed in), the hidden function's seed, and a contextual bandit's weight for x
(from the run in Bandit mode or a saved state, over as many skills as the page composes)
beside the oracle's w*(x).

The page reads and writes bandit states only inside the session's `files` directory (`lab gui
--files`), by paths relative to it (`inside`), and replaces an existing file only when asked."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

import bandits
from lab.gui.fields import MAX_SEED, NumberRule, read_whole
from lab.gui.state import SessionState
from lab.loop.preferences import CONTEXT_DIM, CONTEXT_HIGH, Preference
from lab.loop.truth import BestWeights

CONTEXT_PRESETS = {
    "middle: all 2.5": CONTEXT_HIGH / 2,
    "low: all 0": 0.0,
    "high: all 5": CONTEXT_HIGH,
}
SEED = NumberRule("the hidden seed", 0, MAX_SEED, whole=True)
LEADING = 5
"""How many leading coordinates of the context the page edits."""


def parse_numbers(text: str, what: str, count: range, low: float, high: float) -> list[float]:
    """Numbers separated by commas or spaces, `len` in `count`, each finite in [low, high]."""
    try:
        numbers = [float(part) for part in re.split(r"[,\s]+", text.strip()) if part]
    except ValueError:
        numbers = []
    if len(numbers) not in count or not all(low <= v <= high for v in numbers):
        size = f"{count.start} to {count.stop - 1}" if len(count) > 1 else str(count.start)
        raise ValueError(
            f"{what} takes {size} numbers in [{low:g}, {high:g}] separated by commas; got {text!r}"
        )
    return numbers


def inside(folder: Path, text: str) -> Path:
    """The file that `text`, a path relative to `folder`, names there (resolved); ValueError,
    naming `folder`, if it is empty, absolute, or leads outside by `..` or a symlink."""
    where = f"{folder}/ (lab gui --files)"
    if not text.strip():
        raise ValueError(f"name a file inside {where}, by a path relative to it")
    if Path(text).is_absolute():
        raise ValueError(
            f"{text!r} is an absolute path: the page reads and writes files only inside "
            f"{where}, by paths relative to it"
        )
    root = folder.resolve()
    path = (root / text).resolve()
    if path == root or not path.is_relative_to(root):
        raise ValueError(
            f"{text!r} leads outside {where}: the page reads and writes files only inside it"
        )
    return path


def checkpointed_bandit(checkpoint: dict[str, Any], file: str, name: str) -> dict[str, Any]:
    """The bandit state of run `name` (or of the first contextual run) in a sweep's checkpoint."""
    listed = checkpoint["runs"]
    if not isinstance(listed, list) or not all(
        isinstance(run, dict) and isinstance(run.get("name"), str) and "bandit" in run
        for run in listed
    ):
        raise ValueError(f"{file} is not a sweep checkpoint: its runs are not runs with a bandit")
    runs = {run["name"]: run["bandit"] for run in listed}
    if name:
        if name not in runs:
            raise ValueError(f"{file} has no run {name!r}; it has {', '.join(runs)}")
        return runs[name]
    contextual = [
        state
        for state in runs.values()
        if isinstance(state, dict) and state.get("name") in bandits.CONTEXTUAL
    ]
    if not contextual:
        raise ValueError(f"{file} holds no contextual run ({', '.join(bandits.CONTEXTUAL)})")
    return contextual[0]


class ContextPanel(SessionState):
    """The context x, paper-contextual's hidden seed, and which bandit answers for x."""

    def set_pref_seed(self, typed: str | int) -> str:
        """The seed of paper-contextual's hidden function, typed."""
        self.pref_seed = read_whole(typed, SEED, self.pref_seed)
        self._context_changed()
        return f"hidden seed = {self.pref_seed} in use"

    def draw_context(self) -> None:
        self.context = Preference("paper-contextual", self.pref_seed).context(self.rng)
        self.changed.add("context_controls")
        self._context_changed()

    def set_context_preset(self, name: str) -> None:
        if name not in CONTEXT_PRESETS:
            raise ValueError(f"context preset must be one of {', '.join(CONTEXT_PRESETS)}")
        self.context = np.full(CONTEXT_DIM, CONTEXT_PRESETS[name])
        self.changed.add("context_controls")
        self._context_changed()

    def set_leading(self, text: str) -> None:
        numbers = parse_numbers(text, f"x[0:{LEADING}]", range(1, LEADING + 1), 0.0, CONTEXT_HIGH)
        context = self.context.copy()
        context[: len(numbers)] = numbers
        self.context = context
        self.changed.add("context_controls")
        self._context_changed()

    @property
    def oracle_for_context(self) -> BestWeights:
        """w*(x) (the weights tied for best) under paper-contextual with the hidden function's
        seed."""
        preference = Preference("paper-contextual", self.pref_seed)
        return self.truth.best(preference.values(self.context), preference.step_cost)

    def load_state(self, path: str) -> None:
        """A contextual bandit from its `state_dict()` saved as JSON, or from a run's checkpoint,
        in `files` (`path` is relative to it).

        A checkpoint of `lab sweep` (`checkpoints/<group>.json`) holds many runs: `PATH#RUN`
        picks the run named RUN, and `PATH` alone its first contextual run.
        """
        file, _, name = path.partition("#")
        found = inside(self.files, file)
        if not found.is_file():
            raise ValueError(f"no file {file!r} in {self.files}/ (paths are relative to it)")
        try:
            state = json.loads(found.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise ValueError(f"{file} is not JSON: {error}") from None
        if isinstance(state, dict) and "runs" in state:
            state = checkpointed_bandit(state, file, name)
        elif name:
            raise ValueError(f"{file} holds one bandit, not runs: drop #{name}")
        bandit = bandits.from_state_dict(state)
        if not bandit.takes_context or bandit.context_dim != CONTEXT_DIM:
            raise ValueError(
                f"{path} holds a {bandit.name} bandit; the context panel needs a contextual one "
                f"({', '.join(bandits.CONTEXTUAL)}) over {CONTEXT_DIM}-dim contexts"
            )
        if bandit.n_skills != len(self.source.names):
            raise ValueError(
                f"{path} holds a bandit over {bandit.n_skills} skills; the page composes "
                f"{len(self.source.names)} ({', '.join(self.source.names)})"
            )
        self.loaded, self.context_bandit = bandit, "loaded"
        self.pref_seed = bandit.seed  # a run's hidden function is seeded like its bandit
        self.changed.add("context_controls")
        self._context_changed()

    def save_state(self, path: str, overwrite: bool = False) -> str:
        """The last bandit run's `state_dict()` as JSON, at `path` in `files` (load it back in
        the context panel); an existing file is replaced only if `overwrite` says so."""
        if self.run is None:
            raise ValueError("no bandit run to save: start one in Bandit mode")
        target = inside(self.files, path)
        shown = self.files / target.relative_to(self.files.resolve())
        if target.exists() and not overwrite:
            raise ValueError(f"{shown} exists: tick overwrite to replace it, or name another file")
        with self.run.lock:
            state = self.run.bandit.state_dict()
        target.parent.mkdir(parents=True, exist_ok=True)
        text = json.dumps(state)
        if overwrite:  # whole or not at all: written beside it, then renamed over it
            partial = target.with_name(f".{target.name}.{os.getpid()}.partial")
            partial.write_text(text)
            os.replace(partial, target)
        else:
            with open(target, "x") as new:  # refused if it appeared meanwhile
                new.write(text)
        return f"saved {self.run.spec.bandit}'s state (t = {state['t']}) to {shown}"

    def apply_bandit_weight(self) -> None:
        """The contextual bandit's weight for x, onto the manual weights."""
        if self.bandit_weight is None:
            raise ValueError(
                "no contextual bandit's weight to apply: start linucb or lints in Bandit mode, "
                "or load a saved state"
            )
        self.raw_weights = self.bandit_weight.copy()
        self.changed |= {"sliders", "w_field"}
        self._decide()

    def _context_changed(self) -> None:
        """After x or the hidden seed changed: a contextual preset's values, the bandit's
        weight."""
        preference = Preference(self.preset, self.pref_seed) if self.preset != "custom" else None
        if preference is not None and preference.contextual:
            self.values = preference.values(self.context)
            self.changed.add("prefs")
            self._curve()
        self.bandit_weight = None
        if self.context_bandit == "loaded":
            self.bandit_weight = self.loaded.best_weight(self.context)
        elif self.context_bandit == "run":
            self.bandit_weight = self.run.choose(self.context)
        self.changed.add("context")
