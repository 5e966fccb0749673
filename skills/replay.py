"""Replay memory of transitions, kept as compact states when the env can picture them.

An env that exposes `state` (its games' compact states, [N, ...]) and the tiles its frames are
made of is remembered by states: a transition of the collect game is 7 + 7 cells (uint8), an
action, a reward and a flag, 27 bytes, so a million transitions fit in 27 MB, and a sampled
batch is pictured when it is sampled. Any other pixel env is remembered by its frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Batch:
    """A sample of transitions: observations as the env's states or frames, whichever is kept."""

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    next_observations: np.ndarray


class ReplayBuffer:
    """A ring buffer of `capacity` transitions of observations shaped `shape`, dtype `dtype`."""

    def __init__(self, capacity: int, shape: tuple[int, ...], dtype: np.dtype) -> None:
        if capacity < 1:
            raise ValueError(f"replay capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.observations = np.zeros((capacity, *shape), dtype=dtype)
        self.next_observations = np.zeros((capacity, *shape), dtype=dtype)
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=bool)
        self.size = 0
        self._next = 0

    @property
    def nbytes(self) -> int:
        arrays = (self.observations, self.next_observations, self.actions, self.rewards)
        return sum(a.nbytes for a in arrays) + self.terminated.nbytes

    def add(
        self,
        observations: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        terminated: np.ndarray,
        next_observations: np.ndarray,
    ) -> None:
        """Append a batch of transitions, overwriting the oldest once full."""
        slots = (self._next + np.arange(len(actions))) % self.capacity
        self.observations[slots] = observations
        self.actions[slots] = actions
        self.rewards[slots] = rewards
        self.terminated[slots] = terminated
        self.next_observations[slots] = next_observations
        self._next = (self._next + len(actions)) % self.capacity
        self.size = min(self.size + len(actions), self.capacity)

    def sample(self, n: int, rng: np.random.Generator) -> Batch:
        """`n` transitions drawn uniformly with replacement."""
        i = rng.integers(0, self.size, n)
        return Batch(
            self.observations[i],
            self.actions[i],
            self.rewards[i],
            self.terminated[i],
            self.next_observations[i],
        )
