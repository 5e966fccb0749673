"""UCB over discretised weights: Eq. 10 of the paper (UCB1 of Auer, Cesa-Bianchi & Fischer 2002).

Each untried arm is played first; then the arm with the largest index

    index_w = mean_w + alpha * sqrt(ln t / n_w)

is played, where ``mean_w`` is the mean of arm ``w``'s ``n_w`` rewards and ``t`` the number of
rewards received so far (all arms). ``alpha = sqrt(2)`` is UCB1; ``alpha = 0`` is greedy.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bandits._core import argmax_rows, check_real
from bandits._rows import Rows
from bandits.arms import FiniteBandit


class UCB(FiniteBandit):
    """UCB (Eq. 10). Parameters: ``alpha >= 0`` (default sqrt 2), ``n_skills`` (default 2),
    ``arms`` (default the 0.1 grid), ``ties`` ("random", "first" or "last")."""

    name = "ucb"

    def __init__(
        self,
        *,
        seed: int,
        alpha: float = math.sqrt(2.0),
        n_skills: int | None = None,
        arms: Any = None,
        ties: str = "random",
    ) -> None:
        super().__init__(seed=seed, n_skills=n_skills, arms=arms, ties=ties)
        self.alpha = check_real("alpha", alpha, low=0.0)
        self.params.update(alpha=self.alpha, ties=self.ties)

    def _row_params(self) -> dict[str, float]:
        return {"alpha": self.alpha}

    @classmethod
    def index_rows(cls, rows: Rows) -> np.ndarray:
        """Eq. 10 per row and arm; ``+inf`` for an untried arm."""
        counts = rows.counts
        n = np.maximum(counts, 1)
        log_t = np.log(np.maximum(rows.t(), 1.0))
        bonus = rows.alpha[:, None] * np.sqrt(log_t[:, None] / n)
        return np.where(counts > 0, rows.sums / n + bonus, np.inf)

    def index(self) -> np.ndarray:
        """Eq. 10 per arm; ``+inf`` for an untried arm."""
        return self.index_rows(Rows.alone(self))[0]

    @classmethod
    def _choose_rows(cls, rows: Rows, x: np.ndarray | None) -> np.ndarray:
        return argmax_rows(cls.index_rows(rows), rows.rngs, rows.ties)

    def info(self, context: Any = None) -> dict[str, np.ndarray]:
        """``arms``, ``counts``, ``means`` (NaN untried) and ``index`` (Eq. 10; inf untried)."""
        return {**super().info(context), "index": self.index()}
