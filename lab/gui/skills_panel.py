"""The Skills panel's part of the session: other skills (shipped, oracle or a directory) of the
same tasks (`lab gui --tasks`) loaded in the background."""

from __future__ import annotations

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
) -> tuple[SkillSource, Truth]:
    """The skills of tasks `names` (`lab.loop.sources.load_source`, the oracle's at `tau`) and
    the truth about them composed by `rule`, greedy (kept in `cache`), every weight of its grid
    played."""
    source = load_source(spec, tau, names)
    truth = Truth(source, truth_layouts, max_steps, Play(rule=rule), cache=cache)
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
            raise ValueError(f"still loading skills {self._loading[0]!r}; wait for them")
        spec = spec.strip()
        future = self._loader.submit(
            load_skills,
            spec,
            self.truth_layouts,
            self.max_steps,
            self.skills_tau,
            self.cache,
            self.rule,
            self.tasks,
        )
        self._loading = (spec, future)
        self.changed.add("skills")
        return f"loading skills {spec!r} ..."

    @property
    def loading(self) -> str:
        """The skills being loaded ("" when none)."""
        return self._loading[0] if self._loading else ""

    def _take_loaded_skills(self) -> None:
        """Once the loader is done: its skills in place of the old, or why not."""
        if not (self._loading and self._loading[1].done()):
            return
        (spec, future), self._loading = self._loading, None
        try:
            self.source, self.truth = future.result()
            self._outcomes = {}
        except Exception as error:  # whatever a bad library does: shown, the old skills stay
            self.messages["skills"] = f"Refused: could not load skills {spec!r}: {error}"
        else:
            self.skills_spec, self.tau = spec, self.source.tau
            self.messages["skills"] = f"loaded skills {spec!r}"
            self._curve()
            self._start(self.layout)
            self._context_changed()
        self.changed |= {"skills", "messages", "sliders", "w_field", "tau_field"}
