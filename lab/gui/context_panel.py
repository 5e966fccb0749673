"""The Context panel's part of the session: a context x (drawn, a preset, or its leading
coordinates typed in), the hidden function's seed, and a contextual bandit's weight for x
(from the run in Bandit mode or a state uploaded through the browser, over as many skills as
the page composes) beside the oracle's w*(x). The page reads and writes no file on the server:
a state comes as an upload and goes as a download (`lab.gui.downloads`)."""

from __future__ import annotations

import json
import re
from typing import Any

import numpy as np

import bandits
from lab.gui.fields import MAX_SEED, NumberRule, read_whole
from lab.gui.state import SessionState
from lab.loop.preferences import CONTEXT_DIM, CONTEXT_HIGH, Preference

CONTEXT_PRESETS = {
    "middle: all 2.5": CONTEXT_HIGH / 2,
    "low: all 0": 0.0,
    "high: all 5": CONTEXT_HIGH,
}
SEED = NumberRule("the hidden seed", 0, MAX_SEED, whole=True)
MAX_UPLOAD_BYTES = 50 * 2**20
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


def checkpointed_bandit(checkpoint: dict[str, Any], file: str) -> tuple[str, dict[str, Any]]:
    """The name and bandit state of the first contextual run in a sweep's checkpoint."""
    listed = checkpoint["runs"]
    if not isinstance(listed, list) or not all(
        isinstance(run, dict) and isinstance(run.get("name"), str) and "bandit" in run
        for run in listed
    ):
        raise ValueError(f"{file} is not a sweep checkpoint: its runs are not runs with a bandit")
    for run in listed:
        state = run["bandit"]
        if isinstance(state, dict) and state.get("name") in bandits.CONTEXTUAL:
            return run["name"], state
    raise ValueError(f"{file} holds no contextual run ({', '.join(bandits.CONTEXTUAL)})")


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

    def load_state(self, upload: tuple[str, bytes]) -> str:
        """A contextual bandit from a file the page uploaded (`(name, content)`): its
        `state_dict()` as JSON (the page's download of a run's state), or a checkpoint of `lab
        sweep` (`checkpoints/<group>.json`: its first contextual run)."""
        file, content = upload
        if len(content) > MAX_UPLOAD_BYTES:
            raise ValueError(f"{file} is {len(content):,} bytes: a bandit state is at most 50 MB")
        try:
            state = json.loads(content)
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise ValueError(f"{file} is not JSON: {error}") from None
        run = ""
        if isinstance(state, dict) and "runs" in state:
            run, state = checkpointed_bandit(state, file)
        try:
            bandit = bandits.from_state_dict(state)
        except ValueError as error:  # its own words, naming what is wrong
            raise ValueError(f"{file}: {error}") from None
        except Exception as error:  # whatever else a wrong file makes it raise
            raise ValueError(f"{file} is not a bandit's state: {error!r}") from None
        if not bandit.takes_context or bandit.context_dim != CONTEXT_DIM:
            raise ValueError(
                f"{file} holds a {bandit.name} bandit; the context panel needs a contextual one "
                f"({', '.join(bandits.CONTEXTUAL)}) over {CONTEXT_DIM}-dim contexts"
            )
        if bandit.n_skills != len(self.source.names):
            raise ValueError(
                f"{file} holds a bandit over {bandit.n_skills} skills; the page composes "
                f"{len(self.source.names)} ({', '.join(self.source.names)})"
            )
        self.loaded, self.context_bandit = bandit, "loaded"
        self.pref_seed = bandit.seed  # a run's hidden function is seeded like its bandit
        self.changed.add("context_controls")
        self._context_changed()
        return f"loaded {bandit.name} (t = {bandit.t}) from {file}" + (
            f", run {run}" if run else ""
        )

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
        """After x, the hidden seed or the truth changed: a contextual preset's values, w*(x)
        (the weights tied for best under paper-contextual with the hidden seed; kept, as the
        context panel is shown again at each of a live run's iterations), the bandit's weight."""
        hidden = Preference("paper-contextual", self.pref_seed)
        self.context_best = (
            self.truth.best(hidden.values(self.context), hidden.step_cost) if self.truth else None
        )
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
