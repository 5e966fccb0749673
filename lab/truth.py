"""The skills a run composes, and the truth about them: mu(w), the exact expected return of w.

`SkillSource` gives the Q-values of the skills: the learned DQN skills (`DQNSkills`, from
frames) or the exact oracle (`OracleSkills`, soft value iteration on the layout). Either way
a greedy policy depends only on the Q-values at the agent's cell, so a layout's value maps
(Q at every free cell) decide the whole episode exactly.

`Truth` uses that: it takes the value maps of `layouts` fixed random layouts once, and for any
weight w plays the composed greedy policy on all of them exactly (`lab.oracle.greedy_returns`),
which gives the probability of collecting each object and the mean episode length. The expected
return under any object values v is then linear in v:

    mu(w; v) = sum_o P_w(o) (v(o) + c) - c E_w[steps]

so a context's mu(w, x) costs one dot product once P_w is known.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Protocol

import numpy as np

import skills
from lab.evaluate import q_maps
from lab.game import FREE_INDEX, N_OBJECTS, random_layouts, task_rewards
from lab.oracle import greedy_returns, soft_value_iteration

GRID = np.round(np.linspace(0.0, 1.0, 101), 2)
"""The weights w of the first skill at which the truth is tabulated: 0, 0.01, ..., 1."""
TRUTH_SEED = 2026


class SkillSource(Protocol):
    names: tuple[str, ...]
    tau: float

    def q(self, frames: np.ndarray, layouts: np.ndarray) -> np.ndarray:
        """Q-values [n_skills, B, 5] of the agents in frames [B, ...] / layouts [B, 7]."""
        ...

    def maps(self, layouts: np.ndarray) -> np.ndarray:
        """Q-values [n_skills, L, 58, 5] of every free cell of each layout."""
        ...

    def describe(self) -> dict:
        """What the skills are, for the run's configuration."""
        ...


class DQNSkills:
    """Learned skills from a library: the shipped ones, or a directory of them."""

    def __init__(self, names: tuple[str, ...], library: str | Path | None = None) -> None:
        self.skills = [skills.load(Path(library) / n if library else n) for n in names]
        self.tau, _ = skills.check_compatible(self.skills)
        self.names = tuple(names)
        self.library = library

    def q(self, frames: np.ndarray, layouts: np.ndarray) -> np.ndarray:
        return np.stack([skill.q(frames).numpy() for skill in self.skills])

    def maps(self, layouts: np.ndarray) -> np.ndarray:
        return np.stack(
            [q_maps(lambda f, s=skill: s.q(f).numpy(), layouts) for skill in self.skills]
        )

    def describe(self) -> dict:
        return {
            "source": str(self.library) if self.library else "shipped",
            "skills": {
                s.task: {k: s.metadata.get(k) for k in ("command", "weights_sha256", "evaluation")}
                for s in self.skills
            },
        }


class OracleSkills:
    """The exact soft Q of each skill's task, at the shipped skills' tau unless told otherwise."""

    def __init__(self, names: tuple[str, ...], tau: float) -> None:
        self.names, self.tau = tuple(names), tau
        self._rewards = np.stack([task_rewards(name) for name in names])
        self._cache: dict[bytes, np.ndarray] = {}

    def _layout_q(self, layouts: np.ndarray) -> np.ndarray:
        """[n_skills, L, 58, 5], computed once per distinct object placement."""
        keys = [np.asarray(layout[1:], dtype=np.int64).tobytes() for layout in layouts]
        new = [i for i, key in enumerate(keys) if key not in self._cache]
        if new:
            solved = np.stack(
                [soft_value_iteration(layouts[new], r, self.tau).q for r in self._rewards], axis=1
            )
            for i, q in zip(new, solved, strict=True):
                self._cache[keys[i]] = q
        return np.stack([self._cache[key] for key in keys], axis=1)

    def q(self, frames: np.ndarray, layouts: np.ndarray) -> np.ndarray:
        maps = self._layout_q(layouts)
        return maps[:, np.arange(len(layouts)), FREE_INDEX[layouts[:, 0]]]

    def maps(self, layouts: np.ndarray) -> np.ndarray:
        return self._layout_q(layouts)

    def forget(self) -> None:
        """Drop the cached solutions (between iterations: layouts do not come back)."""
        self._cache.clear()

    def describe(self) -> dict:
        return {"source": "oracle", "tau": self.tau}


def _key(w: float) -> float:
    """A weight as the outcome table keys it (w and a float-noise copy of it share a row)."""
    return round(float(w), 12)


class Truth:
    """mu(w) for two skills, exactly, over `layouts` fixed random layouts; see the module doc."""

    def __init__(self, source: SkillSource, n_layouts: int = 1000, max_steps: int = 1000) -> None:
        if len(source.names) != 2:
            raise ValueError(f"runs compose two skills, got {len(source.names)}: {source.names}")
        self.layouts = random_layouts(np.random.default_rng(TRUTH_SEED), n_layouts)
        self.maps = source.maps(self.layouts)
        self.tau, self.max_steps = source.tau, max_steps
        self._outcomes: dict[float, tuple[np.ndarray, float]] = {}
        self._grid: tuple[np.ndarray, np.ndarray] | None = None

    def outcomes(self, w: float) -> tuple[np.ndarray, float]:
        """P(collect object o) [6] and E[steps] of the composed greedy policy at weight w."""
        key = _key(w)
        if key not in self._outcomes:
            self.prepare([key])
        return self._outcomes[key]

    def prepare(self, weights: Iterable[float]) -> None:
        """Play every weight not seen yet on all layouts, in one batched pass."""
        new = sorted({_key(w) for w in weights} - self._outcomes.keys())
        if not new:
            return
        n = len(self.layouts)
        q = np.concatenate([skills.compose(self.maps, [w, 1.0 - w], self.tau) for w in new])
        _, steps, collected = greedy_returns(
            q, np.tile(self.layouts, (len(new), 1)), np.zeros(N_OBJECTS), max_steps=self.max_steps
        )
        for k, w in enumerate(new):
            got, took = collected[k * n : (k + 1) * n], steps[k * n : (k + 1) * n]
            share = np.bincount(got[got >= 0], minlength=N_OBJECTS) / n
            self._outcomes[w] = share, float(took.mean())

    def mean_return(self, w: float, values: np.ndarray, step_cost: float) -> float:
        share, steps = self.outcomes(w)
        return float(share @ (values + step_cost) - step_cost * steps)

    def curve(self, values: np.ndarray, step_cost: float) -> np.ndarray:
        """mu at every weight of `GRID`: one product with the tabulated outcomes."""
        if self._grid is None:
            self.prepare(GRID)
            table = [self._outcomes[_key(w)] for w in GRID]
            self._grid = np.stack([share for share, _ in table]), np.array([s for _, s in table])
        shares, steps = self._grid
        return shares @ (np.asarray(values) + step_cost) - step_cost * steps

    def best(self, values: np.ndarray, step_cost: float) -> tuple[float, float]:
        """The best weight on `GRID` and its expected return."""
        mu = self.curve(values, step_cost)
        return float(GRID[mu.argmax()]), float(mu.max())
