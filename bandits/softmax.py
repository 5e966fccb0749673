"""Softmax (Boltzmann) exploration over discretised weights: Eq. 11 of the paper.

Each untried arm is played first (so no mean is a phantom zero); then arm ``w`` is drawn with
probability

    p_w = exp(mean_w / tau) / sum_v exp(mean_v / tau)

(computed with the maximum mean subtracted, so large returns cannot overflow).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bandits._core import argmax_tied, check_real
from bandits.arms import FiniteBandit


class Softmax(FiniteBandit):
    """Softmax (Eq. 11). Parameters: temperature ``tau > 0`` (default 0.2, the paper's best),
    ``n_skills``, ``arms``, ``ties`` (which untried arm goes first)."""

    name = "softmax"

    def __init__(
        self,
        *,
        seed: int,
        tau: float = 0.2,
        n_skills: int | None = None,
        arms: Any = None,
        ties: str = "random",
    ) -> None:
        super().__init__(seed=seed, n_skills=n_skills, arms=arms, ties=ties)
        self.tau = check_real("tau", tau, low=0.0, low_open=True)
        self.params.update(tau=self.tau, ties=self.ties)

    def probabilities(self) -> np.ndarray:
        """Eq. 11 over the arms' means; NaN until every arm has been tried."""
        means = self.means
        if np.isnan(means).any():
            return np.full(self.n_arms, np.nan)
        z = np.exp((means - means.max()) / self.tau)
        return z / z.sum()

    def _choose(self, x: np.ndarray | None) -> int:
        untried = self.counts == 0
        if untried.any():
            return argmax_tied(untried.astype(float), self._rng, self.ties)
        return int(self._rng.choice(self.n_arms, p=self.probabilities()))

    def info(self, context: Any = None) -> dict[str, np.ndarray]:
        """``arms``, ``counts``, ``means`` and ``probabilities`` (Eq. 11; NaN until all tried)."""
        return {**super().info(context), "probabilities": self.probabilities()}
