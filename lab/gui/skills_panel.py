"""The Skills panel's part of the session: other skills (shipped, oracle or a directory) of the
same tasks (`lab gui --tasks`) loaded in the background, and the oracle's truth about them
computed there (the page's first skills' too: the page is served before it is ready, and shows
its progress)."""

from __future__ import annotations

import concurrent.futures
from collections.abc import Callable
from pathlib import Path

from lab.gui.state import SessionState
from lab.loop.sources import SKILLS, SkillSource, load_source
from lab.loop.truth import Play, Truth


def load_skills(
    spec: str,
    truth_layouts: int,
    max_steps: int,
    tau: float | None = None,
    cache: Path | None = None,
    rule: str = "eq9",
    names: tuple[str, ...] = SKILLS,
    source: SkillSource | None = None,
    started: Callable[[Truth], None] = lambda truth: None,
) -> tuple[SkillSource, Truth]:
    """The skills of tasks `names` (`lab.loop.sources.load_source`, the oracle's at `tau`;
    `source` if given) and the truth about them composed by `rule`, greedy (kept in `cache`),
    every weight of its grid played; `started` is handed the truth before it is played (to
    watch its `progress`)."""
    source = source or load_source(spec, tau, names)
    truth = Truth(source, truth_layouts, max_steps, Play(rule=rule), cache=cache)
    started(truth)
    truth.tabulate()
    return source, truth


class SkillsPanel(SessionState):
    """Load other skills (shipped, oracle or a directory) without stalling the live view."""

    def request_skills(self, spec: str) -> str:
        """Load other skills of the same tasks in the background (shipped, oracle or a
        directory)."""
        if self.run and self.run.going:
            raise ValueError("a bandit run is going on these skills: stop it first")
        if self._loading:
            raise ValueError(f"{self.loading_text()} (wait for them)")
        spec = spec.strip()
        self._load(spec)
        return f"loading skills {spec!r} ..."

    def _load(self, spec: str, source: SkillSource | None = None) -> None:
        """Load skills `spec` (or take `source`, loaded already) and their truth in the
        background."""
        self._computing = None
        future = self._loader.submit(
            load_skills,
            spec,
            self.truth_layouts,
            self.max_steps,
            self.skills_tau,
            self.cache,
            self.rule,
            self.tasks,
            source,
            lambda truth: setattr(self, "_computing", truth),
        )
        self._loading = (spec, future)
        self.changed.add("skills")

    def wait_for_skills(self, timeout: float | None = None) -> None:
        """Until the skills being loaded and their truth are taken in (or the loader's failure
        said); for scripts and tests, which read the truth at once."""
        if self._loading:
            concurrent.futures.wait([self._loading[1]], timeout)
            self._take_loaded_skills()

    @property
    def loading(self) -> str:
        """The skills being loaded ("" when none)."""
        return self._loading[0] if self._loading else ""

    @property
    def truth_progress(self) -> float:
        """The share of the loading skills' truth computed so far (0 before it starts)."""
        return self._computing.progress if self._computing else 0.0

    def loading_text(self) -> str:
        """What the loader is doing, in words ("" when nothing)."""
        if not self._loading:
            return ""
        return (
            f"loading skills {self.loading!r} and the oracle's truth over {self.truth_layouts} "
            f"layouts: {100 * self.truth_progress:.0f}% ..."
        )

    def _take_loaded_skills(self) -> None:
        """Once the loader is done: its skills in place of the old, or why not; while it works,
        its progress."""
        if not self._loading:
            return
        if not self._loading[1].done():
            if self.truth_progress - self._progress_shown >= 0.01:
                self._progress_shown = self.truth_progress
                self.changed |= {"skills", "curve"}
            return
        self._progress_shown = 0.0
        (spec, future), self._loading = self._loading, None
        try:
            self.source, self.truth = future.result()
            self._outcomes = {}
        except Exception as error:  # whatever a bad library does: shown, the old skills stay
            self.say("skills", f"Refused: could not load skills {spec!r}: {error}")
        else:
            self.skills_spec, self.tau = spec, self.source.tau
            self.say("skills", f"loaded skills {spec!r} and their truth")
            self._curve()
            self._start(self.layout)
            self._context_changed()
        self.changed |= {"skills", "messages", "sliders", "w_field", "tau_field"}
