"""`Session`: everything the page of `lab gui` shows and changes, in plain Python (no browser
needed), advanced by one loop thread (`lab.gui.server`).

The panels' logic lives in a mixin each, joined here: Skills (`skills_panel`), Manual weights
(`weights_panel`), Preferences (`preferences_panel`), Context (`context_panel`), Watch
(`watch_panel`), Bandit mode (`bandit_panel`); the state they share is declared in
`lab.gui.state`. This module sets it up, routes the page's requests to the panels, and takes
in what the background threads (a skill loader, a `BackgroundRun`) finished.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

import skills
from lab.env.collect import check_max_steps
from lab.env.vector import CollectVectorEnv
from lab.gui.bandit_panel import BanditPanel
from lab.gui.context_panel import ContextPanel
from lab.gui.preferences_panel import PreferencesPanel
from lab.gui.skills_panel import SkillsPanel, load_skills
from lab.gui.watch_panel import AT_END, BOARD_RATE, WatchPanel
from lab.gui.weights_panel import WeightsPanel
from lab.loop.preferences import Preference
from lab.loop.sources import SKILLS


class Session(SkillsPanel, WeightsPanel, PreferencesPanel, ContextPanel, WatchPanel, BanditPanel):
    """Everything the page shows and changes, advanced by one loop thread; no browser needed.

    Callers apply requests (`apply`, as the page's `Mailbox` holds them), let time pass (`tick`,
    `poll`) and read the attributes (`lab.gui.state.SessionState` lists them); `changed` names
    the parts that changed since it was last cleared. It composes the skills of `tasks` (two to
    six, in the order of their weights; `lab gui --tasks`).
    """

    def __init__(
        self,
        skills_spec: str = "shipped",
        truth_layouts: int = 1000,
        max_steps: int = 1000,
        seed: int = 0,
        record: str | Path = "",
        files: str | Path = "recordings",
        overwrite_record: bool = False,
        skills_tau: float | None = None,
        cache: Path | None = None,
        rule: str = "eq9",
        tasks: tuple[str, ...] = SKILLS,
        stream_to: str | None = None,
    ) -> None:
        self.truth_layouts, self.max_steps = truth_layouts, check_max_steps(max_steps)
        self.skills_tau, self.cache = skills_tau, cache
        self.rule, self.composition = rule, skills.composition(rule)
        self.record = Path(record) if record else None
        self.overwrite_record = overwrite_record
        self.stream_to = stream_to
        self.files = Path(files)
        self.rng = np.random.default_rng(seed)
        self.changed, self.messages = set(), {}
        # Skills
        self.skills_spec, self.tasks = skills_spec, tuple(tasks)
        self.source, self.truth = load_skills(
            skills_spec, truth_layouts, max_steps, skills_tau, cache, rule, self.tasks
        )
        self._loading = None
        self._loader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="load-skills")
        # Manual weights: equal (two skills: w = 0.5)
        self.raw_weights = np.full(len(self.source.names), 1.0)
        self.tau = self.source.tau
        # Preferences
        paper = Preference("paper", 0)
        self.preset, self.values, self.step_cost = "paper", paper.values(), paper.step_cost
        self._outcomes = {}
        # Context
        self.pref_seed = 0
        self.context = Preference("paper-contextual", 0).context(self.rng)
        self.loaded, self.context_bandit, self.bandit_weight = None, "", None
        # Bandit mode
        self.run, self.runs_started, self._seen_view = None, 0, None
        # Watch
        self.env = CollectVectorEnv(1, max_steps=max_steps, autoreset_mode=AutoresetMode.DISABLED)
        self.playing, self.speed, self.at_end = False, 10.0, AT_END[0]
        self.board_rate = float(BOARD_RATE)
        self.last_episode, self.episodes = "", 0
        self._handlers = self._request_handlers()
        self._curve()
        self.new_layout()
        self._context_changed()

    def apply(self, requests: dict[str, Any]) -> None:
        """Apply what the page asked for, in order; a refused request leaves a message for its
        section, a good one clears it (or leaves the line it returns)."""
        for key, value in requests.items():
            name, _, index = key.partition("/")
            section, handler = self._handlers[name]
            try:
                said = handler(int(index), value) if index else handler(value)
                self.messages[section] = said if isinstance(said, str) else ""
            except (ValueError, OSError) as error:
                self.messages[section] = f"Refused: {error}"
            self.changed.add("messages")

    def _request_handlers(self) -> dict[str, tuple[str, Callable[..., Any]]]:
        """Request name: (the page's section that shows its message, what applies it)."""
        return {
            "skills": ("skills", self.request_skills),
            "w": ("weights", self.set_w),
            "weight": ("weights", self.set_weight),
            "tau": ("weights", self.set_tau),
            "preset": ("preferences", self.set_preset),
            "value": ("preferences", self.set_value),
            "step_cost": ("preferences", self.set_step_cost),
            "pref_seed": ("context", self.set_pref_seed),
            "draw_context": ("context", lambda _: self.draw_context()),
            "context_preset": ("context", self.set_context_preset),
            "leading": ("context", self.set_leading),
            "apply_bandit_weight": ("context", lambda _: self.apply_bandit_weight()),
            "load_state": ("context", self.load_state),
            "save_state": ("context", lambda request: self.save_state(**request)),
            "layout": ("watch", self.set_layout),
            "new_layout": ("watch", lambda _: self.new_layout()),
            "restart": ("watch", lambda _: self.restart()),
            "play": ("watch", self.play),
            "step": ("watch", lambda count: [self.step() for _ in range(count)]),
            "speed": ("watch", self.set_speed),
            "at_end": ("watch", self.set_at_end),
            "board_rate": ("watch", self.set_board_rate),
            "start_run": ("bandit", lambda request: self.start_run(**request)),
            "pause_run": ("bandit", self.pause_run),
            "stop_run": ("bandit", lambda _: self.stop_run()),
        }

    def poll(self) -> None:
        """Take in what the background threads finished: loaded skills, a run's iterations."""
        self._take_loaded_skills()
        self._take_run_news()

    def close(self) -> None:
        """Stop the bandit run (closing its recording) and the skill loader."""
        if self.run:
            self.run.stop()
        self._loader.shutdown(wait=False, cancel_futures=True)
