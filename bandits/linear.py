"""Contextual bandits over discretised weights with a linear payoff per arm (disjoint models).

Both keep, per arm ``w``, the ridge statistics of the contexts it was played in:

    A_w = l2_lambda * I + sum x x^T,   b_w = sum reward * x,   theta_w = A_w^-1 b_w,

and maintain ``A_w^-1`` directly by the Sherman-Morrison formula, O(d^2) per update, and
``theta_w`` by the same rank-one step (recursive least squares), O(d), which keeps it equal to
``A_w^-1 b_w`` up to rounding (``b_w`` is kept too, in the saved state):

    u = A^-1 x,   s = 1 + x^T u,   A^-1 <- A^-1 - u u^T / s,   theta <- theta + u (r - theta.x) / s.

``u`` for every arm is what the scores need anyway (``x^T A_w^-1 x = x . u_w``): the select
keeps the chosen arm's (``pending_u``), and the update starts from it.

* ``linucb``: LinUCB with disjoint linear models (Li, Chu, Langford & Schapire 2010, Alg. 1;
  Eq. 13 and 14 of the paper): play the arm maximising
  ``p_w = theta_w . x + alpha * sqrt(x^T A_w^-1 x)``. Same definition as MABWiser's
  ``LearningPolicy.LinUCB(alpha, l2_lambda)`` (which re-inverts A with ``np.linalg.inv``).
* ``lints``: linear Thompson sampling (Agrawal & Goyal 2013, "Thompson sampling for contextual
  bandits with linear payoffs", Alg. 1, one model per arm): draw
  ``theta~_w ~ N(theta_w, v^2 A_w^-1)`` with ``v = R * sqrt(24 / epsilon * d * ln(1 / delta))``
  for every arm, play the arm maximising ``theta~_w . x``. Only the score ``theta~_w . x`` is
  used, and it is normal, ``N(theta_w . x, v^2 x^T A_w^-1 x)``, independently per arm (disjoint
  models): so each arm's score is drawn directly, ``theta_w . x + v sqrt(x^T A_w^-1 x) z_w``
  with ``z_w`` standard normal. The choices have exactly Alg. 1's distribution, without a d x d
  Cholesky factor per update or d normals per arm and round. (A state saved when theta~ was
  drawn whole holds the same arrays: it loads, and goes on with these draws.)

Contexts are vectors of ``context_dim`` finite numbers (the paper: d = 100, x in [0, 5]^100).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bandits._core import argmax_rows, check_int, check_real, packed, unpacked
from bandits._rows import Rows
from bandits.arms import ArmsBandit


class LinearBandit(ArmsBandit):
    """Per-arm ridge statistics shared by LinUCB and LinTS."""

    takes_context = True

    def __init__(
        self,
        *,
        seed: int,
        context_dim: int,
        l2_lambda: float,
        n_skills: int | None,
        arms: Any,
        ties: str,
    ) -> None:
        super().__init__(seed=seed, n_skills=n_skills, arms=arms, ties=ties)
        self.context_dim = check_int("context_dim", context_dim, low=1)
        self.l2_lambda = check_real("l2_lambda", l2_lambda, low=0.0, low_open=True)
        d = self.context_dim
        self.A_inv = np.tile(np.eye(d) / self.l2_lambda, (self.n_arms, 1, 1))
        self.b = np.zeros((self.n_arms, d))
        self.theta = np.zeros((self.n_arms, d))
        self.pending_u = np.zeros(d)
        self.params.update(context_dim=d, l2_lambda=self.l2_lambda, ties=self.ties)

    batch_arrays = ("counts", "A_inv", "b", "theta", "pending_u", "arms")

    @classmethod
    def estimates_rows(cls, rows: Rows, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per row and arm, for the row's context ``x[i]``: the estimated payoff
        ``theta_w . x``, the width ``sqrt(x^T A_w^-1 x)`` and ``u_w = A_w^-1 x``."""
        n, arms, d, _ = rows.A_inv.shape
        column = x[:, :, None]
        a_inv_x = (rows.A_inv.reshape(n, arms * d, d) @ column).reshape(n, arms, d)
        quad = (a_inv_x @ column)[:, :, 0]
        return (rows.theta @ column)[:, :, 0], np.sqrt(np.maximum(quad, 0.0)), a_inv_x

    @staticmethod
    def _keep_pending(rows: Rows, a_inv_x: np.ndarray, choices: np.ndarray) -> None:
        """Keep each row's ``u = A^-1 x`` of its chosen arm for the update."""
        rows.pending_u[...] = a_inv_x[np.arange(len(choices)), choices]

    def estimates(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per arm: the estimated payoff ``theta_w . x`` and the width ``sqrt(x^T A_w^-1 x)``."""
        mean, width, _ = self.estimates_rows(Rows.alone(self), x[None])
        return mean[0], width[0]

    @classmethod
    def _learn_rows(
        cls, rows: Rows, choices: np.ndarray, rewards: np.ndarray, x: np.ndarray | None
    ) -> None:
        assert x is not None
        played = (np.arange(len(choices)), choices)
        u = rows.pending_u
        u_over_s = u / (1.0 + np.einsum("ij,ij->i", x, u))[:, None]
        step = np.empty(rows.A_inv.shape[2:])
        for i, arm in enumerate(choices.tolist()):
            # one arm's d x d matrix per row, in place; the outer product through BLAS (np.dot:
            # 4x faster than matmul, 10x faster than a stacked outer product of all rows)
            np.dot(u[i, :, None], u_over_s[i, None, :], out=step)
            rows.A_inv[i, arm] -= step
        rows.b[played] += rewards[:, None] * x
        theta = rows.theta[played]
        rows.theta[played] = theta + u_over_s * (rewards - np.einsum("ij,ij->i", x, theta))[:, None]
        rows.counts[played] += 1

    def _state(self) -> dict[str, Any]:
        return {
            "counts": self.counts.tolist(),
            "A_inv": packed(self.A_inv),
            "b": packed(self.b),
            "theta": packed(self.theta),
        }

    def _load(self, state: dict[str, Any]) -> None:
        self.counts = np.array(state["counts"], dtype=np.int64)
        self.A_inv = unpacked(state["A_inv"])
        self.b = unpacked(state["b"])
        self.theta = unpacked(state["theta"])
        self.pending_u = np.zeros(self.context_dim)
        if self._pending is not None:  # saved between select and update: u as select made it
            rows = Rows.alone(self)
            _, _, a_inv_x = self.estimates_rows(rows, self._pending_context[None])
            self._keep_pending(rows, a_inv_x, np.array([self._pending]))

    def best_weight(self, context: Any = None) -> np.ndarray:
        """The greedy arm for ``context``: the highest ``theta_w . x`` (ties: lower index)."""
        x = self._check_context(context)
        assert x is not None
        return self.arms[int(np.argmax(self.theta @ x))].copy()


class LinUCB(LinearBandit):
    """LinUCB (Eq. 13, 14). Parameters: ``alpha >= 0`` (default 1.0), ``context_dim`` (default
    100), ``l2_lambda > 0`` (default 1.0), ``n_skills``, ``arms``, ``ties``."""

    name = "linucb"

    def __init__(
        self,
        *,
        seed: int,
        alpha: float = 1.0,
        context_dim: int = 100,
        l2_lambda: float = 1.0,
        n_skills: int | None = None,
        arms: Any = None,
        ties: str = "random",
    ) -> None:
        super().__init__(
            seed=seed,
            context_dim=context_dim,
            l2_lambda=l2_lambda,
            n_skills=n_skills,
            arms=arms,
            ties=ties,
        )
        self.alpha = check_real("alpha", alpha, low=0.0)
        self.params["alpha"] = self.alpha

    def _row_params(self) -> dict[str, float]:
        return {"alpha": self.alpha}

    @classmethod
    def _choose_rows(cls, rows: Rows, x: np.ndarray | None) -> np.ndarray:
        """Per row: the arm of the highest Eq. 14 score for the row's context."""
        assert x is not None
        mean, width, a_inv_x = cls.estimates_rows(rows, x)
        choices = argmax_rows(mean + rows.alpha[:, None] * width, rows.rngs, rows.ties)
        cls._keep_pending(rows, a_inv_x, choices)
        return choices

    def info(self, context: Any = None) -> dict[str, np.ndarray]:
        """For ``context``: ``arms``, ``counts``, ``means`` (theta_w . x), ``bonus``
        (alpha * sqrt(x^T A_w^-1 x)) and ``scores`` (their sum, Eq. 14)."""
        x = self._check_context(context)
        assert x is not None
        mean, width = self.estimates(x)
        bonus = self.alpha * width
        return {
            "arms": self.arms.copy(),
            "counts": self.counts.copy(),
            "means": mean,
            "bonus": bonus,
            "scores": mean + bonus,
        }


class LinTS(LinearBandit):
    """Linear Thompson sampling. Parameters: ``R >= 0`` (default 0.01, the paper's best),
    ``delta`` in (0, 1) (default 0.5), ``epsilon`` in (0, 1] (default 0.5), ``context_dim``
    (default 100), ``l2_lambda > 0`` (default 1.0: A&G's B = I), ``n_skills``, ``arms``,
    ``ties``."""

    name = "lints"

    def __init__(
        self,
        *,
        seed: int,
        R: float = 0.01,
        delta: float = 0.5,
        epsilon: float = 0.5,
        context_dim: int = 100,
        l2_lambda: float = 1.0,
        n_skills: int | None = None,
        arms: Any = None,
        ties: str = "random",
    ) -> None:
        super().__init__(
            seed=seed,
            context_dim=context_dim,
            l2_lambda=l2_lambda,
            n_skills=n_skills,
            arms=arms,
            ties=ties,
        )
        self.R = check_real("R", R, low=0.0)
        self.delta = check_real("delta", delta, low=0.0, high=1.0, low_open=True, high_open=True)
        self.epsilon = check_real("epsilon", epsilon, low=0.0, high=1.0, low_open=True)
        self.v = self.R * math.sqrt(
            24.0 / self.epsilon * self.context_dim * math.log(1 / self.delta)
        )
        self.params.update(R=self.R, delta=self.delta, epsilon=self.epsilon)
        self.last_scores = np.full(self.n_arms, np.nan)

    batch_arrays = ("counts", "A_inv", "b", "theta", "pending_u", "last_scores", "arms")

    def _row_params(self) -> dict[str, float]:
        return {"v": self.v}

    @classmethod
    def _choose_rows(cls, rows: Rows, x: np.ndarray | None) -> np.ndarray:
        assert x is not None
        mean, width, a_inv_x = cls.estimates_rows(rows, x)
        z = np.stack([rng.standard_normal(mean.shape[1]) for rng in rows.rngs])
        rows.last_scores[...] = mean + rows.v[:, None] * width * z
        choices = argmax_rows(rows.last_scores, rows.rngs, rows.ties)
        cls._keep_pending(rows, a_inv_x, choices)
        return choices

    def _load(self, state: dict[str, Any]) -> None:
        super()._load(state)
        self.last_scores = np.full(self.n_arms, np.nan)

    def info(self, context: Any = None) -> dict[str, np.ndarray]:
        """For ``context``: ``arms``, ``counts``, ``means`` (theta_w . x), ``std`` (the
        standard deviation v * sqrt(x^T A_w^-1 x) of a drawn score ``theta~_w . x``) and
        ``last_scores`` (the scores drawn by the last select(), for its own context; NaN
        before the first and after load_state_dict). Draws nothing: introspection leaves the
        random stream alone."""
        x = self._check_context(context)
        assert x is not None
        mean, width = self.estimates(x)
        return {
            "arms": self.arms.copy(),
            "counts": self.counts.copy(),
            "means": mean,
            "std": self.v * width,
            "last_scores": self.last_scores.copy(),
        }
