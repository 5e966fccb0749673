"""The user's preferences: what the bandit's reward, an episode's return, is measured in.

A preference gives each object kind a value v(o) and every step a cost c, scored like the base
tasks: every step gives -c, except the pickup of o, which gives v(o) instead; an episode that
times out scores its step costs only. Presets:

- `paper`: the purple circle and the beige square worth +1, the other objects -1, c = 0.1.
- `paper-contextual`: each iteration draws a context x in [0, 5]^100; a hidden function of x,
  drawn from the run's seed and never shown to the bandit, sets the two objects' values:
  s(x) = sigmoid(2 u.(x - 2.5) / sd) with u a random unit vector and sd = 5 / sqrt(12) the
  standard deviation of u.x, and v(purple circle) = 2 s - 1, v(beige square) = 1 - 2 s; the
  other objects stay at -1. So the best weight of the purple circle rises with u.x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import bandits
from lab.env.game import OBJECTS, STEP_REWARD

PRESETS = ("paper", "paper-contextual")
CONTEXT_DIM = 100
CONTEXT_HIGH = 5.0


def preset_for(bandit: str) -> str:
    """The paper's preset of a bandit: paper-contextual for a contextual one, else paper."""
    return "paper-contextual" if bandit in bandits.CONTEXTUAL else "paper"


@dataclass(frozen=True)
class Preference:
    """Object values (maybe depending on a context) and a step cost; see the module docstring."""

    preset: str
    seed: int
    step_cost: float = -STEP_REWARD

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"unknown preset {self.preset!r}; presets: {', '.join(PRESETS)}")

    @property
    def contextual(self) -> bool:
        return self.preset == "paper-contextual"

    def _direction(self) -> np.ndarray:
        u = np.random.default_rng([self.seed, 7]).normal(size=CONTEXT_DIM)
        return u / np.linalg.norm(u)

    def context(self, rng: np.random.Generator) -> np.ndarray | None:
        """A fresh context x_t (None for a context-free preset)."""
        return rng.uniform(0.0, CONTEXT_HIGH, CONTEXT_DIM) if self.contextual else None

    def values(self, context: np.ndarray | None = None) -> np.ndarray:
        """v(o) for the six objects, in the order of `lab.env.game.OBJECTS`."""
        values = np.full(len(OBJECTS), -1.0)
        purple, beige = OBJECTS.index("purple_circle"), OBJECTS.index("beige_square")
        if not self.contextual:
            values[[purple, beige]] = 1.0
            return values
        spread = CONTEXT_HIGH / np.sqrt(12.0)
        s = 1.0 / (1.0 + np.exp(-2.0 * self._direction() @ (context - CONTEXT_HIGH / 2) / spread))
        values[purple], values[beige] = 2 * s - 1, 1 - 2 * s
        return values
