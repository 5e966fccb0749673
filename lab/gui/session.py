"""`Session`: everything the page of `lab gui` shows and changes, in plain Python (no browser
needed), advanced by one loop thread (`lab.gui.server`).

The panels' logic lives in a mixin each, joined here: Skills (`skills_panel`), Manual weights
(`weights_panel`), Preferences (`preferences_panel`), Context (`context_panel`), Watch
(`watch_panel`), Bandit mode (`bandit_panel`); the state they share is declared in
`lab.gui.state`. This module sets it up, routes the page's requests to the panels, and takes
in what the background threads (a skill loader, a `BackgroundRun`) finished.
"""

from __future__ import annotations

import time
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
from lab.gui.skills_panel import SkillsPanel
from lab.gui.state import ALL_PARTS, MESSAGE_SECONDS, SET_BY_SESSION, TYPED
from lab.gui.watch_panel import AT_END, BOARD_RATE, WatchPanel
from lab.gui.weights_panel import WeightsPanel
from lab.loop.preferences import Preference
from lab.loop.sources import SKILLS, load_source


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
        self.rng = np.random.default_rng(seed)
        self.changed, self.messages, self.refusals, self._said_at = set(), {}, {}, {}
        # Skills: the truth about them computed in the background (the page shows its progress)
        self.skills_spec, self.tasks = skills_spec, tuple(tasks)
        self.source, self.truth = load_source(skills_spec, skills_tau, self.tasks), None
        self._loader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="load-skills")
        self._progress_shown = 0.0
        self._load(skills_spec, self.source)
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
        self.run, self.runs_started, self._seen_view, self.run_best = None, 0, None, np.nan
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
        """Apply what the page asked for, in order. A typed field's refused value is kept under
        its key in `refusals` until the field holds a value in use again; another request's
        refusal or news is its section's message for `MESSAGE_SECONDS`. Whatever a request
        raises is said in the page, and the session goes on."""
        for key, value in requests.items():
            name, _, index = key.partition("/")
            section, handler = self._handlers[name]
            try:
                said = handler(int(index), value) if index else handler(value)
            except (ValueError, OSError) as error:
                said = f"Refused: {error}"
            except Exception as error:  # a bug: said in the page, which goes on
                said = f"Failed: {error!r}"
                self.changed |= ALL_PARTS
            said = said if isinstance(said, str) else ""
            if name in TYPED:
                if said.startswith(("Refused", "Failed")):
                    self.refusals[key] = said
                    self.changed.add("messages")
                    continue
                self.refusals.pop(key, None)
            self.say(section, said)
        self._settle()

    def recover(self, section: str, what: str, error: Exception) -> None:
        """After `error` escaped `what` (a bug): say so in `section`, show every part again."""
        self.say(section, f"Failed: {what}: {error!r}; the page goes on")
        self.changed |= ALL_PARTS

    def section_message(self, section: str) -> str:
        """What `section` shows under its controls: its typed fields' refusals, then its
        message."""
        lines = [said for key, said in self.refusals.items() if self._section_of(key) == section]
        if self.messages.get(section):
            lines.append(self.messages[section])
        return "\n\n".join(lines)

    def _section_of(self, key: str) -> str:
        return self._handlers[key.partition("/")[0]][0]

    def _settle(self) -> None:
        """Forget the refusals of fields the session has just set to the values in use, and the
        messages older than `MESSAGE_SECONDS`."""
        for group, names in SET_BY_SESSION.items():
            if group in self.changed:
                for key in [k for k in self.refusals if k.partition("/")[0] in names]:
                    del self.refusals[key]
                    self.changed.add("messages")
        now = time.monotonic()
        for section, said in self.messages.items():
            if said and now - self._said_at.get(section, now) > MESSAGE_SECONDS:
                self.messages[section] = ""
                self.changed.add("messages")

    def _request_handlers(self) -> dict[str, tuple[str, Callable[..., Any]]]:
        """Request name: (the page's section that shows its message, what applies it)."""
        return {
            "skills": ("skills", self.request_skills),
            "w": ("weights", self.set_w),
            "w_typed": ("weights", self.set_typed_w),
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
            "watch_run": ("bandit", lambda _: self.watch_run()),
        }

    def poll(self) -> None:
        """Take in what the background threads finished (loaded skills, a run's iterations),
        and let old messages go."""
        self._take_loaded_skills()
        self._take_run_news()
        self._settle()

    def close(self) -> None:
        """Stop the bandit run (closing its recording) and the skill loader."""
        if self.run:
            self.run.stop()
        self._loader.shutdown(wait=False, cancel_futures=True)
