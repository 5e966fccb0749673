"""How good a learned skill is, measured against the exact oracle.

- `play_greedy` plays a Q-function's greedy policy from fixed layouts in the batched env, one
  forward pass per step for all the games still going.
- `greedy_episode` plays one layout's greedy episode and keeps its frames and actions.
- `evaluate_skill` scores a skill on layouts it did not train on: success (its goal object
  picked up), greedy loops (episodes that reach the step limit without picking anything up),
  mean return against the optimal mean return (shortest paths), and mean |Q - Q*|
  over every free cell and action, Q* from soft value iteration at the skill's tau and gamma.

A greedy episode that has picked nothing up after N_FREE (58) steps never will: the policy is
deterministic and, until a pickup, the state is the agent's cell alone, so it has met a cell
twice and goes round that loop for ever. Any step limit of at least 58 therefore gives the same
successes and loops (`LOOP_STEPS`); only the returns of the loops depend on it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from lab.env import ENV_ID
from lab.env.game import FREE_CELLS, FREE_INDEX, N_FREE, draw_layouts, task_rewards
from lab.oracle.exact import shortest_path_values, soft_value_iteration

QFunction = Callable[[np.ndarray], np.ndarray]
"""Frames uint8 [B, 84, 84, 3] to Q-values [B, 5]."""
LOOP_STEPS = N_FREE
"""A greedy episode with no pickup after this many steps is a loop (see the module docstring)."""


def play_greedy(
    q: QFunction, layouts: np.ndarray, task: str, max_steps: int = 1000
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Returns (returns, steps, collected object index or -1) of each layout's greedy episode."""
    n = len(layouts)
    env = gym.make_vec(ENV_ID, num_envs=n, task=task, max_steps=max_steps, copy=False)
    frames, _ = env.reset(options={"layout": layouts})
    returns, steps, collected = np.zeros(n), np.zeros(n, dtype=np.int64), np.full(n, -1)
    going = np.ones(n, dtype=bool)
    actions = np.zeros(n, dtype=np.int64)
    while going.any():
        actions[going] = np.asarray(q(frames[going])).argmax(axis=1)
        frames, rewards, terminated, truncated, info = env.step(actions)
        returns[going] += rewards[going]
        steps[going] = info["steps"][going]
        collected[going] = info["collected"][going]
        going &= ~(terminated | truncated)
    return returns, steps, collected


@dataclass(frozen=True)
class Episode:
    """One greedy episode from a layout."""

    frames: np.ndarray
    """the frames acted on, uint8 [steps, 84, 84, 3] (the last action's outcome not drawn)"""
    actions: np.ndarray
    """the action taken on each frame [steps]"""
    reward: float
    """the episode's return"""
    collected: int
    """the index of the object picked up, or -1 (the step limit came first)"""


def greedy_episode(q: QFunction, layout: np.ndarray, task: str, max_steps: int = 1000) -> Episode:
    """The greedy episode of `q` from `layout` [7], as `play_greedy` plays it, with its frames."""
    frames, actions = [], []

    def watched(frame: np.ndarray) -> np.ndarray:
        values = np.asarray(q(frame))
        frames.append(frame[0].copy())
        actions.append(int(values[0].argmax()))
        return values

    returns, _, collected = play_greedy(watched, np.asarray(layout)[None], task, max_steps)
    return Episode(np.stack(frames), np.array(actions), float(returns[0]), int(collected[0]))


def cell_states(layouts: np.ndarray) -> np.ndarray:
    """Layouts [L * 58, 7]: each layout with the agent on each free cell, in cell order."""
    states = np.repeat(layouts, N_FREE, axis=0)
    states[:, 0] = np.tile(FREE_CELLS, len(layouts))
    return states


def q_maps(q: QFunction, layouts: np.ndarray, batch: int = 256) -> np.ndarray:
    """The Q-values [L, 58, 5] of every free cell of each layout, as `q` sees them: frames
    drawn `batch` at a time (a thousand layouts' 58,000 frames at once would take 1.2 GB)."""
    states = cell_states(layouts)
    out = None
    for i in range(0, len(states), batch):
        values = np.asarray(q(draw_layouts(states[i : i + batch])))
        if out is None:  # written in place: a batch's result kept alive would pin its heap
            out = np.empty((len(states), *values.shape[1:]), dtype=values.dtype)
        out[i : i + batch] = values
    return out.reshape(len(layouts), N_FREE, -1)


def evaluate_skill(
    q: QFunction,
    task: str,
    tau: float,
    gamma: float,
    layouts: np.ndarray,
    q_layouts: int = 100,
    max_steps: int = 1000,
) -> dict[str, float]:
    """Scores of a skill's greedy policy (episodes cut at `max_steps`) and Q-values on
    `layouts`; see the module docstring."""
    rewards = task_rewards(task)
    returns, steps, collected = play_greedy(q, layouts, task, max_steps)
    starts = FREE_INDEX[layouts[:, 0]]
    optimal = shortest_path_values(layouts, rewards)[np.arange(len(layouts)), starts]
    subset = layouts[:q_layouts]
    q_star = soft_value_iteration(subset, rewards, tau, gamma).q
    return {
        "layouts": len(layouts),
        "success_rate": float(np.isin(collected, np.flatnonzero(rewards > 0)).mean()),
        "loops": int((collected < 0).sum()),
        "mean_return": float(returns.mean()),
        "optimal_mean_return": float(optimal.mean()),
        "return_ratio": float(returns.mean() / optimal.mean()),
        "mean_steps": float(steps.mean()),
        "mean_abs_q_error": float(np.abs(q_maps(q, subset) - q_star).mean()),
        "q_error_layouts": len(subset),
    }
