"""Gaussian Thompson sampling over discretised weights (the paper's "TS", Sec. 4; Agrawal &
Goyal 2013, "Further optimal regret bounds for Thompson sampling", Gaussian version).

Each arm's mean reward ``m_w`` has the prior N(mu0, sigma0^2); a reward is N(m_w, sigma^2) with
known noise ``sigma`` (default 1, unit variance). After ``n_w`` rewards summing to ``S_w`` the
exact conjugate posterior is N(mean_w, var_w) with

    1 / var_w = 1 / sigma0^2 + n_w / sigma^2,
    mean_w    = var_w * (mu0 / sigma0^2 + S_w / sigma^2).

Each round one value is drawn from every arm's posterior and the largest is played. Untried
arms draw from the prior (mu0 is the paper's "initial mu").
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bandits._core import argmax_rows, check_real
from bandits._rows import Rows
from bandits.arms import FiniteBandit


class Thompson(FiniteBandit):
    """Gaussian Thompson sampling. Parameters: ``mu0`` (default 0.0), ``sigma0 > 0`` (default
    1.0), ``sigma > 0`` (reward noise, default 1.0), ``n_skills``, ``arms``, ``ties``."""

    name = "thompson"

    def __init__(
        self,
        *,
        seed: int,
        mu0: float = 0.0,
        sigma0: float = 1.0,
        sigma: float = 1.0,
        n_skills: int | None = None,
        arms: Any = None,
        ties: str = "random",
    ) -> None:
        super().__init__(seed=seed, n_skills=n_skills, arms=arms, ties=ties)
        self.mu0 = check_real("mu0", mu0)
        self.sigma0 = check_real("sigma0", sigma0, low=0.0, low_open=True)
        self.sigma = check_real("sigma", sigma, low=0.0, low_open=True)
        self.params.update(mu0=self.mu0, sigma0=self.sigma0, sigma=self.sigma, ties=self.ties)

    def _row_params(self) -> dict[str, float]:
        return {"mu0": self.mu0, "sigma0": self.sigma0, "sigma": self.sigma}

    @classmethod
    def posterior_rows(cls, rows: Rows) -> tuple[np.ndarray, np.ndarray]:
        """Per row and arm: the posterior mean and variance of the arm's mean reward."""
        prior_precision = (1.0 / rows.sigma0**2)[:, None]
        noise = (rows.sigma**2)[:, None]
        precision = prior_precision + rows.counts / noise
        mean = (rows.mu0[:, None] * prior_precision + rows.sums / noise) / precision
        return mean, 1.0 / precision

    def posterior(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-arm posterior mean and variance of the arm's mean reward."""
        mean, var = self.posterior_rows(Rows.alone(self))
        return mean[0], var[0]

    @classmethod
    def _choose_rows(cls, rows: Rows, x: np.ndarray | None) -> np.ndarray:
        mean, var = cls.posterior_rows(rows)
        z = np.stack([rng.standard_normal(mean.shape[1]) for rng in rows.rngs])
        return argmax_rows(mean + np.sqrt(var) * z, rows.rngs, rows.ties)

    def info(self, context: Any = None) -> dict[str, np.ndarray]:
        """``arms``, ``counts``, ``means``, ``posterior_mean`` and ``posterior_std``."""
        mean, var = self.posterior()
        return {**super().info(context), "posterior_mean": mean, "posterior_std": np.sqrt(var)}
