"""`lab/Collect-v0`, batched: N games stepped at once in numpy (`gymnasium.make_vec`).

Game i behaves bit for bit as a single `CollectEnv` would with the same seed: `reset(seed=s)`
seeds game i with s + i (or seed[i] for a list), each game draws its layouts from a generator of
its own, and rewards, terminations, truncations and frames are computed by the same code.

Autoreset (gymnasium's NEXT_STEP mode, as in `CartPoleVectorEnv`): a game that terminated or was
truncated at step t is reset at step t + 1, whatever its action; that step returns the new
episode's first frame, reward 0, terminated and truncated False, and `info["steps"]` 0. So a
transition whose previous step ended an episode is not a transition of the game; training code
drops it. With `autoreset_mode=AutoresetMode.DISABLED`, a game that ended stays as it ended
(its actions ignored, reward 0, flags False) until `reset(options={"reset_mask": ...})`: each
game then draws exactly one layout per reset, however long the other games play on.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from lab.env.collect import check_max_steps
from lab.env.game import (
    BOARD_TILES,
    FRAME_SHAPE,
    N_ACTIONS,
    N_OBJECTS,
    Games,
    check_layout,
    draw_layouts,
    parse_task,
    random_layout,
    task_rewards,
    tile_maps,
)


class CollectVectorEnv(VectorEnv):
    """N collect-objects games from pixels, stepped together.

    Args:
        num_envs: how many games.
        task: the goal objects, as for `CollectEnv`.
        max_steps: steps after which an episode that has not terminated is truncated.
        max_episode_steps: gymnasium's name for a step limit (`gym.make_vec(...,
            max_episode_steps=N)`, as `gym.make` takes it): the lower of the two limits applies.
        render_mode: None or "rgb_array" (`render()` then returns the N current frames).
        copy: return a fresh array of frames from `reset` and `step`; with False, a read-only
            view of the env's own buffer, which the next step rewrites in place.
        autoreset_mode: NEXT_STEP (the default) or DISABLED, see the module docstring.

    `reset(options={"layout": cells})` fixes the layouts: one layout for every game, or [N, 7];
    `options={"reset_mask": mask}` resets only the games where the mask is True. `info` holds
    "steps" [N] and "collected" [N]: the index in `lab.env.game.OBJECTS` of the object each game
    picked up this step, -1 where none; with gymnasium's masks "_steps" (every game) and
    "_collected" (the games that picked something up). `state` is the compact state: the
    layouts [N, 7]; `draw` turns compact states back into frames, and `tile_map` into the index
    of the tile in `tiles` that each board cell shows (replay buffers store states, not frames).
    """

    metadata = {  # noqa: RUF012
        "render_modes": ["rgb_array"],
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int,
        task: str = "purple_circle",
        max_steps: int = 1000,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        copy: bool = True,
        autoreset_mode: AutoresetMode = AutoresetMode.NEXT_STEP,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.num_envs = int(num_envs)
        self.task = "|".join(parse_task(task))
        self.object_rewards = task_rewards(task)
        self.max_steps = check_max_steps(max_steps)
        if max_episode_steps is not None:
            self.max_steps = min(self.max_steps, check_max_steps(max_episode_steps))
        self.render_mode = render_mode
        self.copy = copy
        modes = (AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED)
        if autoreset_mode not in modes:
            raise ValueError(f"autoreset_mode must be one of {modes}, got {autoreset_mode!r}")
        self.metadata = {**self.metadata, "autoreset_mode": autoreset_mode}
        self.single_observation_space = spaces.Box(0, 255, FRAME_SHAPE, dtype=np.uint8)
        self.single_action_space = spaces.Discrete(N_ACTIONS)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs = [seeding.np_random()[0] for _ in range(self.num_envs)]
        self._games = Games(self.num_envs)
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._ended = np.zeros(self.num_envs, dtype=bool)
        self._no_collection = np.full(self.num_envs, -1, dtype=np.int64)

    @property
    def state(self) -> np.ndarray:
        """The current layouts, uint8 [N, 7]: each game's agent cell, then its objects' cells."""
        return self._games.layouts.astype(np.uint8)

    def rng_states(self) -> list[dict[str, Any]]:
        """Each game's generator state (plain JSON), for checkpoints."""
        return [rng.bit_generator.state for rng in self._rngs]

    def set_rng_states(self, states: list[dict[str, Any]]) -> None:
        """Restore the generators saved by `rng_states`: the next layouts are the same again."""
        if len(states) != self.num_envs:
            raise ValueError(f"{len(states)} generator states for {self.num_envs} games")
        for rng, state in zip(self._rngs, states, strict=True):
            rng.bit_generator.state = state

    tiles = BOARD_TILES
    """The pixels uint8 [15, 8, 8, 3] of every tile a board cell can show."""

    @staticmethod
    def draw(states: np.ndarray) -> np.ndarray:
        """The frames [M, 84, 84, 3] of compact states [M, 7], exactly as observed."""
        return draw_layouts(states)

    @staticmethod
    def tile_map(states: np.ndarray) -> np.ndarray:
        """Which of `tiles` each board cell of compact states [M, 7] shows, int64 [M, 10, 10]."""
        return tile_maps(states)

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, dtype=bool)))
        layouts = options.pop("layout", None)
        if options:
            raise ValueError(
                f"unknown reset options {sorted(options)}; allowed: ['layout', 'reset_mask']"
            )
        if mask.shape != (self.num_envs,) or mask.dtype != bool:
            raise ValueError(f"reset_mask must be {self.num_envs} booleans, got {mask!r}")
        games = np.flatnonzero(mask)
        seeds = self._seeds(seed)
        for game in games:
            if seeds[game] is not None:
                self._rngs[game] = seeding.np_random(seeds[game])[0]
        if layouts is None:
            self._reset_games(games)
        else:
            self._games.place(games, self._check_layouts(layouts)[games])
            self._steps[games] = 0
        self._ended[games] = False
        return self._frames(), self._info(self._no_collection.copy())

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        actions = np.asarray(actions)
        if (
            actions.shape != (self.num_envs,)
            or not np.issubdtype(actions.dtype, np.integer)
            or actions.min() < 0
            or actions.max() >= N_ACTIONS
        ):
            raise ValueError(
                f"actions must be {self.num_envs} ints in 0..{N_ACTIONS - 1}, got {actions!r}"
            )
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        collected = self._no_collection.copy()
        playing = ~self._ended
        games = np.flatnonzero(playing)
        rewards[games], terminated[games], collected[games] = self._games.step(
            games, actions[games], self.object_rewards
        )
        self._steps[games] += 1
        truncated = playing & ~terminated & (self._steps >= self.max_steps)
        if self.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP:
            self._reset_games(np.flatnonzero(self._ended))
            self._ended = terminated | truncated
        else:
            self._ended |= terminated | truncated
        return self._frames(), rewards, terminated, truncated, self._info(collected)

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self._games.frames.copy()
        return None

    def _info(self, collected: np.ndarray) -> dict[str, Any]:
        """The step's info, with gymnasium's `_key` masks of the games each key holds."""
        return {
            "steps": self._steps.copy(),
            "_steps": np.ones(self.num_envs, dtype=bool),
            "collected": collected,
            "_collected": collected >= 0,
        }

    def _reset_games(self, games: np.ndarray) -> None:
        layouts = [random_layout(self._rngs[game]) for game in games]
        self._games.place(games, np.array(layouts, dtype=np.int64).reshape(-1, 1 + N_OBJECTS))
        self._steps[games] = 0

    def _frames(self) -> np.ndarray:
        if self.copy:
            return self._games.frames.copy()
        view = self._games.frames.view()
        view.flags.writeable = False
        return view

    def _seeds(self, seed: int | list[int | None] | None) -> list[int | None]:
        """Each game's seed: None keeps a game's generator going, as a single env's reset does."""
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, int | np.integer):
            return [int(seed) + i for i in range(self.num_envs)]
        if len(seed) != self.num_envs:
            raise ValueError(f"seed must be an int or {self.num_envs} seeds, got {seed!r}")
        return list(seed)

    def _check_layouts(self, layouts: Any) -> np.ndarray:
        array = np.asarray(layouts)
        if array.ndim == 1 or (array.ndim == 2 and array.shape[1] == 2):
            return np.tile(check_layout(array), (self.num_envs, 1))
        if len(array) != self.num_envs:
            raise ValueError(f"layout must be one layout or {self.num_envs}, got {len(array)}")
        return np.stack([check_layout(layout) for layout in array])
