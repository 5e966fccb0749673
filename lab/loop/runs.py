"""Algorithm 1 of the paper over many runs at once (`Runs`), each streamed to a Rerun recording.

    for t = 1..T:
        w_t = bandit.select(x_t)            # x_t: the context, for contextual presets
        Q_t = compose(skills, w_t, tau)     # Eq. 9
        R_t = one episode acting on Q_t     # greedily (or Boltzmann at tau), from pixels
        bandit.update(w_t, R_t, x_t)

`Runs` advances many independent runs together: one batched env step and one forward pass of
each skill per step serve all of them (over the distinct frames only: runs that share a seed
share their layouts, and often their paths), and each run's results are identical to running
it alone with its seed (its bandit, contexts, layouts and action sampling each draw from
generators of that run's own); their bandits advance together too (`bandits.Batch`, each
run's choices exactly its bandit's alone). The truth (`lab.loop.truth.Truth`) gives each
iteration's regret against the oracle's best weight. Each run writes one .rrd
(`lab.record.writer`), written within half a second of each iteration and streamed to a viewer
with `stream_to`; `batched` runs hold what they log until `flush()` (a sweep flushes at its
checkpoints).
`state_dict()` between iterations, given back as `Runs(..., state=...)`, resumes the runs
exactly where they were (their recordings too).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

import bandits
import lab
import skills
from bandits.arms import ArmsBandit
from lab.env.game import SIZE, episode_returns
from lab.env.vector import CollectVectorEnv
from lab.loop.preferences import Preference
from lab.loop.results import (
    RunResult,
    best_vector,
    interval,
    regret_rates,
    replicate_settings,
)
from lab.loop.sources import SkillSource
from lab.loop.specs import RunSpec
from lab.loop.truth import GRID, Truth
from lab.record.sinks import compact
from lab.record.writer import RunRecording


def derived(spec: RunSpec, preference: Preference, n_skills: int) -> dict[str, Any]:
    """Bandit parameters a run sets itself: the number of skills it composes, and a contextual
    bandit's context dimension, its preset's."""
    if spec.bandit in bandits.CONTEXTUAL and preference.contextual:
        return {"n_skills": n_skills, "context_dim": preference.context_dim}
    return {"n_skills": n_skills}


class Runs:
    """Independent runs of Algorithm 1, advanced together one iteration at a time."""

    def __init__(
        self,
        specs: list[RunSpec],
        source: SkillSource,
        truth: Truth,
        max_steps: int = 1000,
        record_to: Callable[[RunSpec], Path | None] = lambda spec: None,
        frames: Callable[[int], bool] = lambda t: True,
        config: dict[str, Any] | None = None,
        state: dict[str, Any] | None = None,
        batched: bool = False,
        stream_to: str | None = None,
    ) -> None:
        self.specs, self.source, self.truth = specs, source, truth
        self.play, self.frames, self.batched = truth.play, frames, batched
        self.compose = skills.composition(truth.play.rule)
        self.preferences = [Preference(s.preset, s.seed) for s in specs]
        self.bandits = [
            bandits.make(s.bandit, seed=s.seed, **{**derived(s, p, len(source.names)), **s.params})
            for s, p in zip(specs, self.preferences, strict=True)
        ]
        self.batch = bandits.Batch(self.bandits)
        """the runs' bandits advanced together (`bandits.Batch`): each as if alone"""
        self.context_rngs = [np.random.default_rng([s.seed, 1]) for s in specs]
        self.action_rngs = [np.random.default_rng([s.seed, 2]) for s in specs]
        self.env = CollectVectorEnv(
            len(specs), max_steps=max_steps, copy=False, autoreset_mode=AutoresetMode.DISABLED
        )
        self.obs, _ = self.env.reset(seed=[s.seed for s in specs])
        self.layouts = self.env.state
        """the layouts [runs, 7] of the episodes the last iteration played (the next one's,
        before the first): agent, then objects"""
        self.t = 0
        self.rewards: list[list[float]] = [[] for _ in specs]
        self._returns = np.zeros((len(specs), 0))
        """`rewards` as an array [runs, room for t or more], whose row means are those of the
        lists bit for bit (`np.mean` sums a row as it sums the list), without a list's copy"""
        self.regret = np.zeros(len(specs))
        """each run's cumulative regret; `regrets` holds it after every iteration"""
        self.regrets: list[list[float]] = [[] for _ in specs]
        self.weight_sums = np.zeros((len(source.names), len(specs)))
        """each run's chosen weights summed: their mean is the paper's best-weight estimate"""
        self.last_weights = np.full((len(source.names), len(specs)), np.nan)
        self._oracles: dict[tuple, dict[str, Any]] = {}
        self.configs = [{**self.run_config(i), **(config or {})} for i in range(len(specs))]
        self.recordings = []
        keep = int(state["t"]) if state else None
        for spec, run_config in zip(specs, self.configs, strict=True):
            path = record_to(spec)
            recording = RunRecording(path, run_config, keep, batched, stream_to) if path else None
            self.recordings.append(recording)
        if state:
            self._restore(state)

    def run_config(self, i: int) -> dict[str, Any]:
        """The configuration of run i, as its recording stores it."""
        spec = self.specs[i]
        config: dict[str, Any] = {
            "name": spec.name,
            "bandit": spec.bandit,
            "params": self.bandits[i].params,
            "given_params": spec.params,
            "seed": spec.seed,
            "preset": spec.preset,
            "contextual": self.preferences[i].contextual,
            "skills": list(self.source.names),
            "skill_source": self.source.describe(),
            "tau": self.source.tau,
            "policy": self.play.policy,
            "policy_tau": self.truth.policy_tau if self.play.policy == "boltzmann" else None,
            "compose": self.play.rule,
            "max_steps": self.env.max_steps,
            "truth_layouts": len(self.truth.layouts),
            "versions": lab.versions(),
        }
        preference = self.preferences[i]
        if not preference.contextual:
            config["oracle"] = self._oracle(preference)
        return config

    def _oracle(self, preference: Preference) -> dict[str, Any]:
        """What the truth says of a context-free preference (its mu(w), w*, mu*), computed once
        for all the runs that share its values and step cost."""
        values, cost = preference.values(), preference.step_cost
        key = (tuple(values.tolist()), cost)
        if key not in self._oracles:
            best = self.truth.best(values, cost)
            grid = {"w": GRID.tolist()} if self.truth.n_skills == 2 else {}
            self._oracles[key] = {
                **grid,
                "weights": self.truth.weights.tolist(),
                "mu": self.truth.curve(values, cost).tolist(),
                "standard_error": self.truth.standard_errors(values, cost).tolist(),
                "best_weight": best.midpoint,
                "best_interval": [best.low, best.high],
                "best_weights": list(best.centre),
                "tied": [list(w) for w in best.tied],
                "best_mean_reward": best.mean_reward,
                "best_standard_error": best.standard_error,
            }
        return self._oracles[key]

    def step_all(self) -> None:
        """One iteration of Algorithm 1 in every run."""
        n = len(self.specs)
        contexts = [
            p.context(rng) for p, rng in zip(self.preferences, self.context_rngs, strict=True)
        ]
        weights = np.ascontiguousarray(self.batch.select(contexts).T)
        self.last_weights = weights
        if self.t > 0:
            self.obs, _ = self.env.reset(options={"reset_mask": np.ones(n, dtype=bool)})
            self.layouts = self.env.state
        recorded = [i for i, r in enumerate(self.recordings) if r and self.frames(self.t)]
        for r in self.recordings:
            if r:
                r.at(self.t)
        if recorded:
            self._log_value_maps(recorded, weights)
        collected, steps = self._play(weights, recorded)
        values = np.stack([p.values(x) for p, x in zip(self.preferences, contexts, strict=True)])
        costs = np.array([p.step_cost for p in self.preferences])
        returns = episode_returns(values, collected, steps, costs)
        self._keep(returns)
        means = np.mean(self._returns[:, : self.t + 1], axis=1)
        self.truth.prepare(weights.T)
        self.weight_sums += weights
        self.batch.update(weights.T, np.asarray(returns, dtype=float), contexts)
        for i, x in enumerate(contexts):
            w = weights[:, i]
            cost = self.preferences[i].step_cost
            oracle = self.configs[i].get("oracle")  # context-free: the best is known already
            best = (
                oracle["best_mean_reward"]
                if oracle
                else self.truth.best_mean_reward(values[i], cost)
            )
            self.regret[i] += best - self.truth.mean_return(w, values[i], cost)
            self.rewards[i].append(float(returns[i]))
            self.regrets[i].append(float(self.regret[i]))
            if self.recordings[i]:
                self._log_iteration(i, w, x, float(means[i]))
        self.source.forget()
        self.t += 1

    def _keep(self, returns: np.ndarray) -> None:
        """This iteration's returns into `_returns`, its room doubled when full."""
        if self.t == self._returns.shape[1]:
            grown = np.zeros((len(self.specs), max(64, 2 * self.t)))
            grown[:, : self.t] = self._returns[:, : self.t]
            self._returns = grown
        self._returns[:, self.t] = returns

    def _play(self, weights: np.ndarray, recorded: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """Every game's episode: the object collected (-1: none) and its steps. A greedy game
        whose agent comes back to a cell it has stood on is in a cycle it never leaves (its
        objects stay put, and its action is a function of the layout): it is scored then as
        the step limit would end it, with no object and `max_steps` steps, unless its frames
        are recorded."""
        n = len(self.specs)
        going = np.ones(n, dtype=bool)
        collected = np.full(n, -1)
        steps = np.zeros(n, dtype=np.int64)
        actions = np.zeros(n, dtype=np.int64)
        greedy = self.play.policy == "greedy"
        stood = np.zeros((n, SIZE * SIZE), dtype=bool)
        watched = np.zeros(n, dtype=bool)
        watched[recorded] = True
        while going.any():
            games = np.flatnonzero(going)
            if greedy:
                cells = self.env.state[games, 0]
                cycling = stood[games, cells] & ~watched[games]
                stood[games, cells] = True
                steps[games[cycling]] = self.env.max_steps
                going[games[cycling]] = False
                games = games[~cycling]
                if not games.size:
                    break
            # Games in the same state see the same frame: one forward pass per distinct frame.
            layouts, first, copies = np.unique(
                self.env.state[games], axis=0, return_index=True, return_inverse=True
            )
            distinct = self.source.q(self.obs[games[first]], layouts)
            q = self.compose(distinct[:, copies.ravel()], weights[:, games], self.source.tau)
            actions[games] = self._act(q, games)
            for i in recorded:
                if going[i]:
                    self.recordings[i].frame(self.obs[i], int(actions[i]))
            self.obs, _, terminated, truncated, info = self.env.step(actions)
            ended = going & (terminated | truncated)
            collected[ended] = info["collected"][ended]
            steps[ended] = info["steps"][ended]
            going &= ~ended
        for i in recorded:
            self.recordings[i].frame(self.obs[i], None)
        return collected, steps

    def _act(self, q: np.ndarray, games: np.ndarray) -> np.ndarray:
        if self.play.policy == "greedy":
            return q.argmax(axis=1)
        logits = (q - q.max(axis=1, keepdims=True)) / self.truth.policy_tau
        p = np.exp(logits) / np.exp(logits).sum(axis=1, keepdims=True)
        return np.array(
            [self.action_rngs[g].choice(q.shape[1], p=row) for g, row in zip(games, p, strict=True)]
        )

    def _log_value_maps(self, recorded: list[int], weights: np.ndarray) -> None:
        layouts, copies = np.unique(self.env.state[recorded], axis=0, return_inverse=True)
        maps = self.source.maps_to_show(layouts)[:, copies.ravel()]  # [n_skills, L, 58, 5]
        composed = self.compose(maps, weights[:, recorded], self.source.tau)
        for j, i in enumerate(recorded):
            named = {name: maps[k, j].max(axis=-1) for k, name in enumerate(self.source.names)}
            self.recordings[i].value_maps({**named, "composed": composed[j].max(axis=-1)})

    def _log_iteration(self, i: int, w: np.ndarray, x: np.ndarray | None, mean: float) -> None:
        recording, bandit = self.recordings[i], self.bandits[i]
        estimate = bandit.best_weight(x)
        mean_weight = self.weight_sums[:, i] / (self.t + 1)
        recording.iteration(
            w, self.rewards[i][-1], mean, float(self.regret[i]), estimate, mean_weight
        )
        if not self.batched:  # batched: the arm counts at each flush
            self._log_arms(i)
        snapshot = self.frames(self.t)  # trees, Zooming's arms and contexts go with the frames
        if snapshot and bandit.name == "hoo":
            recording.hoo_tree(bandit.info(x))
        if snapshot and bandit.name == "zooming":
            recording.zooming_arms(bandit.info(x))
        if snapshot and x is not None:
            recording.context(x)
            preference = self.preferences[i]
            if self.truth.n_skills == 2:
                recording.oracle_curve(
                    GRID, self.truth.curve(preference.values(x), preference.step_cost)
                )

    def _log_arms(self, i: int) -> None:
        bandit = self.bandits[i]
        if isinstance(bandit, ArmsBandit):
            self.recordings[i].arms(bandit.counts, bandit.arms)

    def flush(self) -> None:
        """Write what the recordings hold (batched runs: with each bandit's arm counts now)."""
        for i, recording in enumerate(self.recordings):
            if recording:
                if self.batched:
                    self._log_arms(i)
                recording.flush()

    def state_dict(self) -> dict[str, Any]:
        """Everything the next iterations depend on, as plain JSON (taken between iterations).

        `runs` holds one entry per run, so runs saved together may be resumed in other groups.
        """
        env_rngs = self.env.rng_states()
        runs = []
        for i, spec in enumerate(self.specs):
            recording = self.recordings[i]
            runs.append(
                {
                    "name": spec.name,
                    "bandit": self.bandits[i].state_dict(),
                    "context_rng": self.context_rngs[i].bit_generator.state,
                    "action_rng": self.action_rngs[i].bit_generator.state,
                    "env_rng": env_rngs[i],
                    "rewards": self.rewards[i],
                    "weight_sums": self.weight_sums[:, i].tolist(),
                    "regrets": self.regrets[i],
                    "recorded_steps": recording.step if recording else 0,
                }
            )
        return {"t": self.t, "runs": runs}

    def _restore(self, state: dict[str, Any]) -> None:
        """Continue from `state_dict()`: the runs go on exactly as if never stopped."""
        saved = [run["name"] for run in state["runs"]]
        if saved != [spec.name for spec in self.specs]:
            raise ValueError(f"the saved runs {saved} are not these runs")
        self.t = int(state["t"])
        runs = state["runs"]
        self.bandits = [bandits.from_state_dict(run["bandit"]) for run in runs]
        self.batch = bandits.Batch(self.bandits)
        for i, run in enumerate(runs):
            self.context_rngs[i].bit_generator.state = run["context_rng"]
            self.action_rngs[i].bit_generator.state = run["action_rng"]
            if self.recordings[i]:  # it goes on from its last iteration
                self.recordings[i].step = int(run["recorded_steps"])
                self.recordings[i].at(self.t - 1)
        self.env.set_rng_states([run["env_rng"] for run in runs])
        self.rewards = [list(run["rewards"]) for run in runs]
        self._returns = np.array(self.rewards, dtype=np.float64).reshape(len(runs), self.t)
        self.weight_sums = np.array([run["weight_sums"] for run in runs], dtype=np.float64).T
        self.regrets = [list(run["regrets"]) for run in runs]
        self.regret = np.array([r[-1] if r else 0.0 for r in self.regrets], dtype=np.float64)

    def result(self, i: int) -> RunResult:
        """Run i's setting and numbers now."""
        spec, preference = self.specs[i], self.preferences[i]
        first, last = regret_rates(np.array(self.regrets[i]))
        return RunResult(
            name=spec.name,
            bandit=spec.bandit,
            params=spec.params,
            seed=spec.seed,
            preset=spec.preset,
            planned=int(self.configs[i].get("iterations", self.t)),
            done=self.t,
            mean_reward=float(np.mean(self.rewards[i])),
            regret=float(self.regret[i]),
            regret_first=first,
            regret_last=last,
            estimate=None if preference.contextual else float(self.bandits[i].best_weight()[0]),
            mean_weight=None if preference.contextual else float(self.weight_sums[0, i] / self.t),
            best_weight=self.configs[i].get("oracle", {}).get("best_weight"),
            best_interval=interval(self.configs[i]),
            best_weights=best_vector(self.configs[i]),
            replicates=replicate_settings(self.configs[i]),
        )

    def close(self) -> None:
        for bandit, recording in zip(self.bandits, self.recordings, strict=True):
            if recording and bandit.name == "hoo":  # the tree as the run left it
                recording.hoo_tree(bandit.info(), final=True)
        self.flush()
        closed = [recording for recording in self.recordings if recording]
        for recording in closed:
            recording.close(compacted=False)
        compact(*(recording.path for recording in closed))
