"""`SessionState`: the state behind the page, declared in one place, grouped by the panel whose
requests change it (any panel may read any of it). `lab.gui.session.Session` sets it up; each
panel's mixin (`lab.gui.*_panel`) subclasses this class for the names it reads.

A panel reads another's derived values by name (`weights`, the manual weights on the simplex,
from weights_panel; `agent`, the agent's cell, from watch_panel), and a panel that changes what
another shows calls that panel's update:

    _curve()            preferences_panel   mu and w* again, after the values or the skills
    _decide()           watch_panel         the composed map and next action, after w or tau
    _start(layout)      watch_panel         a fresh episode on a layout
    _context_changed()  context_panel       the context's values and bandit weight again
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

import bandits
from lab.env.vector import CollectVectorEnv
from lab.loop.sources import SkillSource
from lab.loop.truth import BestWeights, Truth

if TYPE_CHECKING:  # a run's module loads Rerun, which the page needs only once a run starts
    from lab.gui.background_run import BackgroundRun, RunView

ALL_PARTS = {"skills", "weights", "curve", "context", "layout", "frame", "maps", "status"}
ALL_PARTS |= {"messages", "sliders", "w_field", "tau_field", "prefs", "context_controls", "bandit"}
ALL_PARTS |= {"at_end"}
"""Every part of the page `changed` can name (a new page shows them all)."""
TYPED = {"tau", "w_typed", "value", "step_cost", "pref_seed"}
"""The requests of typed fields (their text, read by `lab.gui.fields`): a refusal stays beside
the field while it holds the refused text."""
SET_BY_SESSION = {
    "w_field": {"w_typed"},
    "tau_field": {"tau"},
    "prefs": {"value", "step_cost"},
    "context_controls": {"pref_seed"},
}
"""The typed fields the session sets to the values in use, by the part of `changed` that says
so (their refusals then go)."""
MESSAGE_SECONDS = 20.0
"""How long a section shows the news or refusal of a request (not of a typed field's): a tab
opened later is not greeted by old news."""


class SessionState:
    """Everything the page shows and changes; see the module docstring.

    `changed` names the parts that changed since the page last showed them: skills, weights,
    curve, context, layout, frame, maps, status, bandit, messages, and the controls whose
    values the session set itself: sliders (the weight sliders), w_field (two skills' typed
    w), tau_field, prefs (preset, values, step cost), preset (the preset alone),
    context_controls (seed, leading coordinates), at_end. A person's accepted edit is never echoed
    back into its control (while a slider is dragged or a number typed, the echo would be older
    than the control); a refused typed value stays in its field, beside its refusal.
    """

    # the session (session.py)
    tasks: tuple[str, ...]
    """the skills composed, in the order of their weights (`lab gui --tasks`, two to six; every
    skill loaded is of these tasks, so the page's weight controls never change)"""
    changed: set[str]
    messages: dict[str, str]
    """the line each section of the page shows under its controls ("Refused: ..." or news),
    for `MESSAGE_SECONDS` after `_said_at`"""
    refusals: dict[str, str]
    """each typed field's refusal (by its request key), while the field holds the text refused"""
    _said_at: dict[str, float]
    rng: np.random.Generator
    """draws the layouts and contexts"""
    truth_layouts: int
    skills_tau: float | None
    """the oracle's tau (`lab gui --tau`; None: the shipped skills')"""
    cache: Path | None
    """where truths are kept between runs (None: nowhere)"""
    rule: str
    """the composition rule (`lab gui --compose`: eq9, or max-weighted, which is not Eq. 9)"""
    composition: Callable[[np.ndarray, object, float], np.ndarray]
    """that rule (`skills.composition`)"""
    max_steps: int
    record: Path | None
    """where a bandit run is recorded (later ones beside it, at the next free FILE-2.rrd,
    FILE-3.rrd, ...), or nowhere"""
    overwrite_record: bool
    """whether the first run may replace an existing `record` (`lab gui --force`)"""

    # Skills (skills_panel.py)
    skills_spec: str
    source: SkillSource
    truth: Truth | None
    """the oracle's truth about `source` (None until the loader has computed the first)"""
    _loading: tuple[str, Future] | None
    """the skills being loaded, and the loader's future (skills, truth)"""
    _computing: Truth | None
    """the truth the loader computes (its `progress` is shown)"""
    _progress_shown: float
    _loader: ThreadPoolExecutor

    # Manual weights (weights_panel.py)
    raw_weights: np.ndarray
    """one raw weight per skill (three or more skills: the sliders' values; two: (w, 1 - w));
    `weights` puts them on the simplex"""
    tau: float

    # Preferences (preferences_panel.py)
    preset: str
    values: np.ndarray
    """v(o) of each object, in the order of `lab.env.game.OBJECTS`"""
    step_cost: float
    mu: np.ndarray | None
    """the oracle's mu at each weight vector of `truth.weights` (two skills: (w, 1 - w) for w
    on `lab.loop.truth.GRID`, so mu(w) is a curve; more: the simplex grid of step 0.1); None
    without a truth"""
    mu_se: np.ndarray | None
    """mu's standard error over the truth's layouts, at each weight vector of `truth.weights`"""
    best: BestWeights | None
    """the oracle's weights tied for best, w* (their midpoint, or centre) and mu there"""
    _outcomes: dict[tuple[float, ...], np.ndarray]
    """each layout's outcomes [layouts, 7] at weights off the grid, as `oracle_at` played them
    (for the truth now: emptied when skills load)"""

    # Context (context_panel.py)
    pref_seed: int
    """the seed of paper-contextual's hidden function"""
    context: np.ndarray
    loaded: bandits.Bandit | None
    context_bandit: str
    """which bandit answers for the context: "run", "loaded" or "" (none)"""
    bandit_weight: np.ndarray | None
    context_best: BestWeights | None
    """the oracle's w*(x) for the context now (None without a truth)"""

    # Watch (watch_panel.py)
    env: CollectVectorEnv
    playing: bool
    speed: float
    at_end: str
    board_rate: float
    last_episode: str
    episodes: int
    layout: np.ndarray
    obs: np.ndarray
    steps: int
    ret: float
    action: int | None
    next_action: int
    over: bool
    collected: int
    maps: np.ndarray
    """each skill's Q at every free cell of the layout [n_skills, 58, 5]"""
    q_here: np.ndarray
    composed: np.ndarray
    """the composed Q (by `rule`) at every free cell [58, 5]"""

    # Bandit mode (bandit_panel.py)
    run: BackgroundRun | None
    """the last run started in the page"""
    run_best: float
    """the oracle's best expected return mu* for the last run's preset (contextual: its mean
    over contexts)"""
    runs_started: int
    _seen_view: RunView | None

    def say(self, section: str, said: str) -> None:
        """`said` under `section`'s controls, for `MESSAGE_SECONDS` ("" clears it)."""
        self.messages[section] = said
        self._said_at[section] = time.monotonic()
        self.changed.add("messages")
