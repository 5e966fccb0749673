"""Exp3 over discretised weights: Eq. 12 of the paper (Auer, Cesa-Bianchi, Freund & Schapire
2002, "The nonstochastic multiarmed bandit problem").

With K arms and weights ``u_w`` (all 1 at the start), arm ``w`` is drawn with probability

    p_w = (1 - gamma) * u_w / sum_v u_v + gamma / K,

and after reward ``x`` in [0, 1] for the drawn arm ``w`` only that arm's weight changes:

    u_w <- u_w * exp(gamma * (x / p_w) / K).

Returns are mapped into [0, 1] by ``x = (reward - low) / (high - low)`` from the declared
``reward_range = (low, high)``; a reward outside it is a ValueError, never clipped. The
default (-101, 1) holds every return of the paper's game (step cost 0.1, object values in
[-1, 1], at most 1000 steps: at worst -0.1 * 999 - 1 = -100.9, at best +1). Returns of
sensible episodes then use only the top few percent of [0, 1], so Exp3 learns slowly: pass a
tighter range when the returns are known to be tighter. Weights are kept as logarithms,
shifted so their maximum is 0, so they never overflow.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from bandits._core import check_real, draw_rows
from bandits._rows import Rows
from bandits.arms import FiniteBandit


class Exp3(FiniteBandit):
    """Exp3 (Eq. 12). Parameters: ``gamma`` in (0, 1] (default 0.1), ``reward_range``
    (default (-101.0, 1.0)), ``n_skills``, ``arms``."""

    name = "exp3"

    def __init__(
        self,
        *,
        seed: int,
        gamma: float = 0.1,
        reward_range: Any = (-101.0, 1.0),
        n_skills: int | None = None,
        arms: Any = None,
    ) -> None:
        super().__init__(seed=seed, n_skills=n_skills, arms=arms)
        self.gamma = check_real("gamma", gamma, low=0.0, high=1.0, low_open=True)
        try:
            low, high = reward_range
        except (TypeError, ValueError):
            raise ValueError(
                f"reward_range must be a pair (low, high) with low < high; got {reward_range!r}"
            ) from None
        low = check_real("reward_range low", low)
        high = check_real("reward_range high", high)
        if not low < high:
            raise ValueError(f"reward_range must have low < high; got {reward_range!r}")
        self.reward_range = (low, high)
        self.log_weights = np.zeros(self.n_arms)
        self.params.update(gamma=self.gamma, reward_range=[low, high])

    batch_arrays = ("counts", "sums", "log_weights", "arms")

    def _row_params(self) -> dict[str, float]:
        low, high = self.reward_range
        return {"gamma": self.gamma, "low": low, "high": high}

    @classmethod
    def probabilities_rows(cls, rows: Rows) -> np.ndarray:
        """The drawing probabilities ``p_w`` of Eq. 12, per row."""
        log_weights = rows.log_weights
        u = np.exp(log_weights - log_weights.max(axis=1, keepdims=True))
        gamma = rows.gamma[:, None]
        return (1.0 - gamma) * u / u.sum(axis=1, keepdims=True) + gamma / log_weights.shape[1]

    def probabilities(self) -> np.ndarray:
        """The drawing probabilities ``p_w`` of Eq. 12."""
        return self.probabilities_rows(Rows.alone(self))[0]

    @classmethod
    def scaled_rows(cls, rows: Rows, rewards: np.ndarray) -> np.ndarray:
        """Each row's reward mapped into [0, 1]; ValueError naming the first reward that lies
        outside its row's ``reward_range``."""
        low, high = rows.low, rows.high
        outside = np.flatnonzero(~((low <= rewards) & (rewards <= high)))
        if outside.size:
            i = outside[0]
            raise ValueError(
                f"reward {float(rewards[i])!r} is outside exp3's reward_range "
                f"[{float(low[i])}, {float(high[i])}]; "
                "declare a reward_range that holds every possible reward"
            )
        return (rewards - low) / (high - low)

    def scaled(self, reward: float) -> float:
        """``reward`` mapped into [0, 1]; ValueError if it lies outside ``reward_range``."""
        return float(self.scaled_rows(Rows.alone(self), np.array([reward], dtype=float))[0])

    @classmethod
    def _choose_rows(cls, rows: Rows, x: np.ndarray | None) -> np.ndarray:
        return draw_rows(cls.probabilities_rows(rows), rows.rngs)

    @classmethod
    def _check_rows(cls, rows: Rows, rewards: np.ndarray) -> None:
        cls.scaled_rows(rows, rewards)

    @classmethod
    def _learn_rows(
        cls, rows: Rows, choices: np.ndarray, rewards: np.ndarray, x: np.ndarray | None
    ) -> None:
        chosen = (np.arange(len(choices)), choices)
        gain = cls.scaled_rows(rows, rewards) / cls.probabilities_rows(rows)[chosen]
        super()._learn_rows(rows, choices, rewards, x)
        log_weights = rows.log_weights
        log_weights[chosen] += rows.gamma * gain / log_weights.shape[1]
        log_weights -= log_weights.max(axis=1, keepdims=True)

    def _state(self) -> dict[str, Any]:
        return {**super()._state(), "log_weights": self.log_weights.tolist()}

    def _load(self, state: dict[str, Any]) -> None:
        super()._load(state)
        self.log_weights = np.array(state["log_weights"], dtype=float)

    def info(self, context: Any = None) -> dict[str, np.ndarray]:
        """``arms``, ``counts``, ``means``, ``probabilities`` (Eq. 12) and ``log_weights``."""
        return {
            **super().info(context),
            "probabilities": self.probabilities(),
            "log_weights": self.log_weights.copy(),
        }
