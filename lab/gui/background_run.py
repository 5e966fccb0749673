"""`BackgroundRun`: one run of Algorithm 1 started from the page, advanced by a worker thread
of its own so that the live view never waits on it; `RunView`, the snapshot the page reads."""

from __future__ import annotations

import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lab.loop.runs import Runs
from lab.loop.sources import SkillSource
from lab.loop.specs import RunSpec
from lab.loop.truth import Truth


@dataclass(frozen=True, eq=False)
class RunView:
    """A bandit run as of its last iteration: a snapshot the worker swaps in whole (two views
    are the same only if they are one object)."""

    t: int
    weights: np.ndarray
    """the weights w_t chosen [t, n_skills], one row an iteration"""
    rewards: np.ndarray
    regret: float
    estimate: np.ndarray | None
    """the bandit's best-weight estimate [n_skills] (None for a contextual bandit)"""
    info: dict[str, np.ndarray]
    choice: tuple[np.ndarray, np.ndarray] | None
    """(the context it was asked about, the contextual bandit's weight for it)"""
    layout: np.ndarray
    """the layout of its last episode (before the first: the first's), agent then objects"""


class BackgroundRun:
    """One run of Algorithm 1 (`lab.loop.runs.Runs`) in a worker thread: pause, resume, stop.

    `view` is the run as of its last iteration; `lock` is held while an iteration runs (take it
    to read the bandit itself); `error` says why the run ended early, if it failed.
    """

    def __init__(
        self,
        spec: RunSpec,
        source: SkillSource,
        truth: Truth,
        iterations: int,
        max_steps: int,
        record: Path | None,
        stream_to: str | None = None,
    ) -> None:
        self.spec, self.iterations, self.record = spec, iterations, record
        config = {"iterations": iterations, "command": "lab gui"}
        self.runs = Runs(
            [spec],
            source,
            truth,
            max_steps,
            record_to=lambda s: record,
            config=config,
            stream_to=stream_to,
        )
        self.bandit = self.runs.bandits[0]
        self.lock = threading.Lock()
        self.context: np.ndarray | None = None
        self.view = self._view([])
        self.error = ""
        self._go, self._stop = threading.Event(), threading.Event()
        self._go.set()
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._work, name="bandit-run", daemon=True)
        self._thread.start()

    @property
    def state(self) -> str:
        """running, paused, stopped (ended early) or finished."""
        if self._done.is_set():
            return "stopped" if self.view.t < self.iterations else "finished"
        return "running" if self._go.is_set() else "paused"

    @property
    def going(self) -> bool:
        """Whether the run has not ended yet (running or paused)."""
        return not self._done.is_set()

    def pause(self) -> None:
        self._go.clear()

    def resume(self) -> None:
        self._go.set()

    def stop(self) -> None:
        """End the run after its current iteration and close its recording."""
        self._stop.set()
        self._go.set()
        self._thread.join()

    def choose(self, context: np.ndarray) -> np.ndarray | None:
        """The contextual bandit's weight for `context` now, or None while an iteration runs
        (the worker answers after it, in `view.choice`)."""
        self.context = context
        if not self.lock.acquire(blocking=False):
            return None
        try:
            return self.bandit.best_weight(context)
        finally:
            self.lock.release()

    def _work(self) -> None:
        weights: list[np.ndarray] = []
        try:
            while not self._stop.is_set() and self.runs.t < self.iterations:
                if not self._go.wait(0.1) or self._stop.is_set():
                    continue
                with self.lock:
                    self.runs.step_all()
                    weights.append(self.runs.last_weights[:, 0].copy())
                    self.view = self._view(weights)
        except Exception as error:  # shown in the page; the run ends, the GUI goes on
            self.error = f"the bandit run failed at iteration {self.runs.t}: {error!r}"
        finally:
            with self.lock:
                self.runs.close()
            self._done.set()

    def _view(self, weights: list[np.ndarray]) -> RunView:
        contextual = self.bandit.takes_context
        x = self.context
        return RunView(
            t=self.runs.t,
            weights=np.array(weights).reshape(len(weights), self.bandit.n_skills),
            rewards=np.array(self.runs.rewards[0]),
            regret=float(self.runs.regret[0]),
            estimate=None if contextual else self.bandit.best_weight(),
            info={} if contextual and x is None else self.bandit.info(x if contextual else None),
            choice=(x, self.bandit.best_weight(x)) if contextual and x is not None else None,
            layout=self.runs.layouts[0].astype(np.int64),
        )
