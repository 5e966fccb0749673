"""The Bandit mode panel's part of the session: Algorithm 1 started, paused and stopped from the
page, in a `BackgroundRun`, over the skills the page composes (the bandit made for their number,
as `lab.loop.runs.Runs` makes it: a bandit that refuses it says why in the page); a contextual
run also answers the Context panel."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

import bandits
from lab.gui.fields import MAX_ITERATIONS, MAX_SEED, NumberRule
from lab.gui.state import SessionState
from lab.loop.preferences import Preference, preset_for
from lab.loop.sources import load_source
from lab.loop.specs import RunSpec, parse_params

if TYPE_CHECKING:
    from lab.gui.background_run import BackgroundRun

CONTEXTS_FOR_BEST = 200
RUN_SEED = NumberRule("the run's seed", 0, MAX_SEED, whole=True)
ITERATIONS = NumberRule("iterations", 1, MAX_ITERATIONS, whole=True)


class BanditPanel(SessionState):
    """One bandit run at a time, on the session's skills and truth, recorded if `record` says."""

    def start_run(self, bandit: str, params: str, seed: str | int, iterations: str | int) -> None:
        """Start Algorithm 1 with `bandit` on its preset (`lab.loop.preferences.preset_for`),
        `seed` and `iterations` as typed: nothing starts unless every value is accepted as it
        is."""
        if self.run and self.run.going:
            raise ValueError("a bandit run is going: stop it first")
        if self._loading:
            raise ValueError(f"{self.loading_text()} (start the run when they are ready)")
        if bandit not in bandits.NAMES:
            raise ValueError(f"unknown bandit {bandit!r}; one of {', '.join(bandits.NAMES)}")
        seed = int(RUN_SEED.read(seed, "no run is started"))
        iterations = int(ITERATIONS.read(iterations, "no run is started"))
        spec = RunSpec(bandit, parse_params(bandit, params), seed, preset_for(bandit))
        # Imported here: a run loads Rerun (over half a second), which the page needs only now.
        from lab.gui.background_run import BackgroundRun
        from lab.loop.runs import derived

        n_skills = len(self.source.names)
        given = {**derived(spec, Preference(spec.preset, spec.seed), n_skills), **spec.params}
        try:  # as the run will make it: bad values, or too many skills for it, refused now
            bandits.make(spec.bandit, seed=spec.seed, **given)
        except ValueError:  # a bandit's own message names the value (n_skills too)
            raise
        except Exception as error:  # whatever else it raises: said in the page, which goes on
            raise ValueError(
                f"{spec.bandit} cannot run on these {n_skills} skills "
                f"({', '.join(self.source.names)}): {error!r}"
            ) from None
        record = self.next_record()
        # its own skills (the run's thread uses them), the same tasks at the same tau
        source = load_source(self.skills_spec, self.skills_tau, self.source.names)
        try:
            run = BackgroundRun(
                spec, source, self.truth, iterations, self.max_steps, record, self.stream_to
            )
        except (RuntimeError, OSError) as error:  # Rerun: RuntimeError for a file it cannot make
            if record is None:
                raise
            raise ValueError(f"cannot record to {record}: {error}") from None
        self.run, self.runs_started = run, self.runs_started + 1
        self.run_best = self.best_return(Preference(spec.preset, spec.seed))
        if bandit in bandits.CONTEXTUAL:
            self.context_bandit, self.pref_seed = "run", spec.seed
            self.changed.add("context_controls")
        elif self.context_bandit == "run":  # the context panel's bandit was the last run's
            self.context_bandit = "loaded" if self.loaded else ""
        self._context_changed()
        self.changed.add("bandit")

    def best_return(self, preference: Preference) -> float:
        """mu*, the oracle's best expected return under `preference`; for a contextual one, its
        mean over `CONTEXTS_FOR_BEST` contexts drawn as a run draws them."""
        if not preference.contextual:
            return self.truth.best_mean_reward(preference.values(), preference.step_cost)
        rng, cost = np.random.default_rng(0), preference.step_cost
        contexts = [preference.context(rng) for _ in range(CONTEXTS_FOR_BEST)]
        return float(
            np.mean([self.truth.best_mean_reward(preference.values(x), cost) for x in contexts])
        )

    def next_record(self) -> Path | None:
        """Where the next run is recorded: `record` for the first (if it is new, or
        `overwrite_record` says so), else the first of FILE-2.rrd, FILE-3.rrd, ... that does
        not exist; None without `record`. No existing file is replaced otherwise."""
        record = self.record
        if record is None:
            return None
        if self.runs_started == 0 and (self.overwrite_record or not record.exists()):
            return record
        number = 2
        while (later := record.with_name(f"{record.stem}-{number}{record.suffix}")).exists():
            number += 1
        return later

    def pause_run(self, paused: bool) -> None:
        run = self._going_run()
        run.pause() if paused else run.resume()
        self.changed.add("bandit")

    def stop_run(self) -> None:
        self._going_run().stop()
        self.changed.add("bandit")

    def _going_run(self) -> BackgroundRun:
        if self.run is None or not self.run.going:
            raise ValueError("no bandit run is going: start one")
        return self.run

    def _take_run_news(self) -> None:
        """What the run's worker did since last asked: its t and weight for the context (if it
        answers the context panel), its error."""
        run = self.run
        if run is None:
            return
        view = run.view
        if view is not self._seen_view:
            self._seen_view = view
            choice = view.choice
            if self.context_bandit == "run":  # the context panel shows the run's t
                self.changed.add("context")
                if choice and choice[0] is self.context:
                    self.bandit_weight = choice[1]
        if run.error and self.messages.get("bandit") != run.error:
            self.messages["bandit"] = run.error
            self.changed.add("messages")
