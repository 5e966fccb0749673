"""Softmax (Boltzmann) exploration over discretised weights: Eq. 11 of the paper.

Each untried arm is played first (so no mean is a phantom zero); then arm ``w`` is drawn with
probability

    p_w = exp(mean_w / tau) / sum_v exp(mean_v / tau)

(computed with the maximum mean subtracted, so large returns cannot overflow).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bandits._core import argmax_rows, check_real, draw_rows, means_of
from bandits._rows import Rows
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

    def _row_params(self) -> dict[str, float]:
        return {"tau": self.tau}

    @classmethod
    def probabilities_rows(cls, rows: Rows) -> np.ndarray:
        """Eq. 11 per row over its arms' means; NaN in a row until its every arm is tried."""
        means = means_of(rows.sums, rows.counts)
        untried = np.isnan(means).any(axis=1)
        means[untried] = 0.0
        z = np.exp((means - means.max(axis=1, keepdims=True)) / rows.tau[:, None])
        p = z / z.sum(axis=1, keepdims=True)
        p[untried] = np.nan
        return p

    def probabilities(self) -> np.ndarray:
        """Eq. 11 over the arms' means; NaN until every arm has been tried."""
        return self.probabilities_rows(Rows.alone(self))[0]

    @classmethod
    def _choose_rows(cls, rows: Rows, x: np.ndarray | None) -> np.ndarray:
        """Per row: an untried arm while there is one (ties by the row's rule), then an arm
        drawn by Eq. 11."""
        untried = rows.counts == 0
        exploring = untried.any(axis=1)
        choices = np.zeros(len(exploring), dtype=np.int64)
        if exploring.any():
            which = np.flatnonzero(exploring)
            ties = [rows.ties[i] for i in which]
            rngs = [rows.rngs[i] for i in which]
            choices[which] = argmax_rows(untried[which].astype(float), rngs, ties)
        if not exploring.all():
            which = np.flatnonzero(~exploring)
            rngs = [rows.rngs[i] for i in which]
            choices[which] = draw_rows(cls.probabilities_rows(rows)[which], rngs)
        return choices

    def info(self, context: Any = None) -> dict[str, np.ndarray]:
        """``arms``, ``counts``, ``means`` and ``probabilities`` (Eq. 11; NaN until all tried)."""
        return {**super().info(context), "probabilities": self.probabilities()}
