"""Discretised weights (the finite and contextual bandits' arms) and their bookkeeping.

Default arms (the paper's 11 arms for two skills): ``w`` in {0.0, 0.1, ..., 1.0}, arm ``w``
being the weight vector ``(w, 1 - w)`` (the first skill's weight is ``w``). For ``n_skills``
skills the default is the simplex grid of step 0.1: every vector of multiples of 0.1 that sums
to 1 (``C(n + 9, 9)`` arms), in lexicographic order of the integer numerators. Users may give
an explicit list of weight vectors instead (``arms=[[0.2, 0.8], [0.5, 0.5]]``), validated.

The algorithms over arms write their maths once over rows of bandits (``bandits._rows``): a
bandit alone chooses and learns as a batch of one.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from bandits._core import Bandit, check_int, means_of, most_pulled
from bandits._rows import Rows

GRID_STEPS = 10
"""The default grid has step 1 / GRID_STEPS = 0.1."""


def weight_grid(n_skills: int) -> np.ndarray:
    """The simplex grid of step 0.1 for ``n_skills`` skills, shape (n_arms, n_skills)."""
    rows = [
        (*head, GRID_STEPS - sum(head))
        for head in itertools.product(range(GRID_STEPS + 1), repeat=n_skills - 1)
        if sum(head) <= GRID_STEPS
    ]
    return np.array(rows, dtype=float) / GRID_STEPS


def check_arms(arms: Any, n_skills: int | None) -> np.ndarray:
    """Validate an explicit list of weight vectors; return it as a (n_arms, n_skills) array."""
    try:
        a = np.array(arms, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"arms must be a list of weight vectors; got {arms!r}") from None
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 2:
        raise ValueError(
            f"arms must be a non-empty list of weight vectors of length >= 2; got shape {a.shape}"
        )
    if n_skills is not None and a.shape[1] != n_skills:
        raise ValueError(f"arms have {a.shape[1]} weights each but n_skills is {n_skills}")
    for i, row in enumerate(a):
        if not np.all(np.isfinite(row)) or np.any(row < 0) or abs(row.sum() - 1.0) > 1e-9:
            raise ValueError(
                f"arm {i} must be finite weights >= 0 summing to 1; got {row.tolist()}"
            )
    if len(np.unique(a, axis=0)) != len(a):
        raise ValueError("arms must be distinct; got a repeated weight vector")
    return a


class ArmsBandit(Bandit):
    """A bandit over a finite set of weight vectors (``arms``), with per-arm pull ``counts``."""

    def __init__(self, *, seed: int, n_skills: int | None, arms: Any, ties: str = "random") -> None:
        if arms is None:
            n = 2 if n_skills is None else check_int("n_skills", n_skills, low=2)
            grid = weight_grid(n)
        else:
            grid = check_arms(
                arms, None if n_skills is None else check_int("n_skills", n_skills, low=2)
            )
            n = grid.shape[1]
        super().__init__(seed=seed, n_skills=n, ties=ties)
        self.arms = grid
        self.params = {"n_skills": n, "arms": None if arms is None else grid.tolist()}
        self.counts = np.zeros(len(grid), dtype=np.int64)

    @property
    def n_arms(self) -> int:
        return len(self.arms)

    def _weight_of(self, choice: int) -> np.ndarray:
        return self.arms[choice]

    @classmethod
    def _weights_rows(cls, rows: Rows, choices: np.ndarray) -> np.ndarray:
        return rows.arms[np.arange(len(choices)), choices]

    def _choose(self, x: np.ndarray | None) -> int:
        return int(self._choose_rows(Rows.alone(self), None if x is None else x[None])[0])

    def _learn(self, choice: int, reward: float, x: np.ndarray | None) -> None:
        rows, rewards = Rows.alone(self), np.array([reward])
        self._check_rows(rows, rewards)
        self._learn_rows(rows, np.array([choice]), rewards, None if x is None else x[None])


class FiniteBandit(ArmsBandit):
    """A context-free bandit over ``arms``: per-arm pull counts and reward sums.

    The mean of an arm is ``sums / counts`` over its real pulls only (no phantom zero pull);
    untried arms have no mean (NaN in ``info``) and every algorithm that needs one plays them
    first. ``best_weight()`` is the most-pulled arm (ties: higher mean, then lower index).
    """

    def __init__(self, *, seed: int, n_skills: int | None, arms: Any, ties: str = "random") -> None:
        super().__init__(seed=seed, n_skills=n_skills, arms=arms, ties=ties)
        self.sums = np.zeros(self.n_arms)

    @property
    def means(self) -> np.ndarray:
        """Mean reward per arm, NaN where untried."""
        return means_of(self.sums, self.counts)

    batch_arrays = ("counts", "sums", "arms")

    @classmethod
    def _learn_rows(
        cls, rows: Rows, choices: np.ndarray, rewards: np.ndarray, x: np.ndarray | None
    ) -> None:
        chosen = (np.arange(len(choices)), choices)
        rows.counts[chosen] += 1
        rows.sums[chosen] += rewards

    def _state(self) -> dict[str, Any]:
        return {"counts": self.counts.tolist(), "sums": self.sums.tolist()}

    def _load(self, state: dict[str, Any]) -> None:
        self.counts = np.array(state["counts"], dtype=np.int64)
        self.sums = np.array(state["sums"], dtype=float)

    def info(self, context: Any = None) -> dict[str, np.ndarray]:
        """``arms`` (n_arms, n_skills), ``counts`` (n_arms,), ``means`` (n_arms,; NaN untried)."""
        self._check_context(context)
        return {"arms": self.arms.copy(), "counts": self.counts.copy(), "means": self.means}

    def best_weight(self, context: Any = None) -> np.ndarray:
        """The most-pulled arm (ties: higher mean, then lower index)."""
        self._check_context(context)
        return self.arms[most_pulled(self.counts, self.means)].copy()
