"""`lab/Collect-v0`: the pixel "collect objects" game as a gymnasium env, one game.

The rules are those of `lab.env.game` (and ../shared/DESIGN.md): a 10 x 10 board, six objects, moves
and a pickup action; picking up any object ends the episode. A base task is a set of goal
objects: every step gives -0.1, except a pickup, which gives +1 for a goal object and -1 for any
other instead. The episode is truncated after `max_steps` steps that did not terminate.

Observations are RGB uint8 frames of 84 x 84 x 3; `render()` returns the same frame. `step`
takes any action `action_space.contains` accepts (an int, a numpy integer, a 0-d integer array
such as Stable-Baselines3's `predict` returns) and 0-d integer tensors.
"""

from __future__ import annotations

import operator
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lab.env.game import (
    FRAME_SHAPE,
    N_ACTIONS,
    OBJECTS,
    Games,
    check_layout,
    parse_task,
    random_layout,
    task_rewards,
)

_GAME = np.zeros(1, dtype=np.int64)


def check_max_steps(max_steps: int) -> int:
    """`max_steps` validated: a whole number of steps, at least 1."""
    if isinstance(max_steps, bool) or not isinstance(max_steps, int | np.integer) or max_steps < 1:
        raise ValueError(f"max_steps must be a whole number >= 1, got {max_steps!r}")
    return int(max_steps)


def check_action(action: Any) -> int:
    """One action as an int: any integer scalar in 0..4, a 0-d array or tensor included."""
    try:
        index = operator.index(action)  # int, numpy integer, 0-d integer array or tensor
    except TypeError:
        index = None
    if index is None or getattr(action, "ndim", 0) != 0 or not 0 <= index < N_ACTIONS:
        raise ValueError(
            f"action must be an integer in 0..{N_ACTIONS - 1} (an int, a numpy integer or a 0-d "
            f"integer array or tensor), got {action!r}"
        )
    return index


class CollectEnv(gym.Env[np.ndarray, np.int64]):
    """Collect objects on a 10 x 10 board from 84 x 84 RGB pixels.

    Args:
        task: the goal objects, e.g. "purple_circle" or "purple_circle|beige_square".
        max_steps: steps after which an episode that has not terminated is truncated.
        render_mode: None or "rgb_array".

    `reset(seed=..., options={"layout": cells})` fixes a layout: 7 board cells (row * 10 + col)
    or (row, col) pairs, the agent's first, then the objects' in the order of
    `lab.env.game.OBJECTS`.
    `info` holds "steps" (steps taken this episode) and "collected" (the object picked up, or
    None). `state` is the compact state: the current layout.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012

    def __init__(
        self, task: str = "purple_circle", max_steps: int = 1000, render_mode: str | None = None
    ) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.task = "|".join(parse_task(task))
        self.object_rewards = task_rewards(task)
        self.max_steps = check_max_steps(max_steps)
        self.render_mode = render_mode
        self.observation_space = spaces.Box(0, 255, FRAME_SHAPE, dtype=np.uint8)
        self.action_space = spaces.Discrete(N_ACTIONS)
        self._games = Games(1)
        self._steps = 0

    @property
    def state(self) -> np.ndarray:
        """The current layout, uint8 [7]: the agent's board cell, then the objects'."""
        return self._games.layouts[0].astype(np.uint8)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        layout = options.pop("layout", None)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; allowed: ['layout']")
        layout = random_layout(self.np_random) if layout is None else check_layout(layout)
        self._games.place(_GAME, layout[None])
        self._steps = 0
        return self._games.frames[0].copy(), {"steps": 0, "collected": None}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        rewards, terminated, collected = self._games.step(
            _GAME, np.array([check_action(action)]), self.object_rewards
        )
        self._steps += 1
        ended = bool(terminated[0])
        truncated = not ended and self._steps >= self.max_steps
        info = {"steps": self._steps, "collected": OBJECTS[collected[0]] if ended else None}
        return self._games.frames[0].copy(), float(rewards[0]), ended, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self._games.frames[0].copy()
        return None
