"""The skills a run composes (`SkillSource`): the learned DQN skills, or the exact oracle's.

Either way a greedy policy depends only on the Q-values at the agent's cell, so a layout's value
maps (Q at every free cell) decide a whole episode exactly; `lab.loop.truth` relies on that.

    source = load_source("shipped")   # or "oracle", or a library directory
    source.q(frames, layouts)         # [n_skills, B, 5]
    source.maps(layouts)              # [n_skills, L, 58, 5]
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Protocol

import numpy as np
import torch

import skills
from lab.env.game import BOARD_TILES, FREE_INDEX, N_FREE, check_tasks, task_rewards, tile_maps
from lab.oracle.evaluate import cell_states, q_maps
from lab.oracle.exact import soft_value_iteration
from skills.compose import check_tau

SKILLS = ("purple_circle", "beige_square")
"""The skills runs compose unless told otherwise (`--tasks`), in the order of their weights."""


class SkillSource(Protocol):
    """What Algorithm 1 needs of the skills it composes."""

    names: tuple[str, ...]
    tau: float
    per_cell: bool
    """True where each cell's Q costs a pass of its own frame (learned skills): a truth then
    asks `q` for the cells its policy visits only, not `maps` for all 58"""

    def q(self, frames: np.ndarray, layouts: np.ndarray) -> np.ndarray:
        """Q-values [n_skills, B, 5] of the agents in frames [B, ...] / layouts [B, 7]."""
        ...

    def maps(self, layouts: np.ndarray) -> np.ndarray:
        """Q-values [n_skills, L, 58, 5] of every free cell of each layout."""
        ...

    def maps_to_show(self, layouts: np.ndarray) -> np.ndarray:
        """`maps` for a picture (a recording's value maps): the same to float rounding, and
        maybe faster; never for the truth."""
        ...

    def forget(self) -> None:
        """Drop what was kept of this iteration's layouts (they do not come back)."""
        ...

    def describe(self) -> dict:
        """What the skills are, for the run's configuration."""
        ...


class DQNSkills:
    """Learned skills from a library: the shipped ones, or a directory of them. With
    `per_cell=False` a truth computes their Q at every cell of its layouts at once (the way it
    did before it asked only for the cells it visits: a baseline for tests and benchmarks)."""

    def __init__(
        self,
        names: tuple[str, ...],
        library: str | Path | None = None,
        per_cell: bool = True,
        tau: float | None = None,
    ) -> None:
        self.per_cell = per_cell
        if library:
            self.skills = [skills.load(Path(library) / n) for n in names]
        else:
            self.skills = [skills.load(n, tau=tau) for n in names]
        self.tau, _ = skills.check_compatible(self.skills)
        self.names = tuple(names)
        self.library = library

    def q(self, frames: np.ndarray, layouts: np.ndarray) -> np.ndarray:
        return np.stack([skill.q(frames).numpy() for skill in self.skills])

    def maps(self, layouts: np.ndarray) -> np.ndarray:
        """Every skill's value maps [n_skills, L, 58, 5], each batch of frames drawn once for
        all the skills."""
        both = q_maps(lambda f: np.stack([s.q(f).numpy() for s in self.skills], axis=1), layouts)
        maps = both.reshape(len(layouts), N_FREE, len(self.skills), -1)
        return np.ascontiguousarray(np.moveaxis(maps, 2, 0))

    def maps_to_show(self, layouts: np.ndarray) -> np.ndarray:
        """`maps` read through the game's tiles (`CellQNetwork.from_tiles`, as training reads
        its batches): equal to 1e-5, a few times faster than drawing 58 frames a layout."""
        cells = torch.from_numpy(tile_maps(cell_states(layouts)))
        tiles = torch.from_numpy(BOARD_TILES)
        with torch.inference_mode():
            q = [skill.network.from_tiles(cells, tiles).numpy() for skill in self.skills]
        return np.stack(q).reshape(len(self.skills), len(layouts), N_FREE, -1)

    def forget(self) -> None:
        """Nothing is kept: a network reads each frame afresh."""

    def describe(self) -> dict:
        return {
            "source": str(self.library) if self.library else "shipped",
            "skills": {
                s.task: {k: s.metadata.get(k) for k in ("command", "weights_sha256", "evaluation")}
                for s in self.skills
            },
        }


class OracleSkills:
    """The exact soft Q of each skill's task, at the shipped skills' tau unless told otherwise."""

    per_cell = False  # soft value iteration solves a layout's 58 cells at once

    def __init__(self, names: tuple[str, ...], tau: float) -> None:
        self.names, self.tau = tuple(names), check_tau(tau)
        self._rewards = np.stack([task_rewards(name) for name in names])
        self._cache: dict[bytes, np.ndarray] = {}

    def _layout_q(self, layouts: np.ndarray) -> np.ndarray:
        """[n_skills, L, 58, 5], computed once per distinct object placement."""
        keys = [np.asarray(layout[1:], dtype=np.int64).tobytes() for layout in layouts]
        new = [i for i, key in enumerate(keys) if key not in self._cache]
        if new:
            solved = np.stack(
                [soft_value_iteration(layouts[new], r, self.tau).q for r in self._rewards], axis=1
            )
            for i, q in zip(new, solved, strict=True):
                self._cache[keys[i]] = q
        return np.stack([self._cache[key] for key in keys], axis=1)

    def q(self, frames: np.ndarray, layouts: np.ndarray) -> np.ndarray:
        maps = self._layout_q(layouts)
        return maps[:, np.arange(len(layouts)), FREE_INDEX[layouts[:, 0]]]

    def maps(self, layouts: np.ndarray) -> np.ndarray:
        return self._layout_q(layouts)

    maps_to_show = maps

    def forget(self) -> None:
        self._cache.clear()

    def describe(self) -> dict:
        return {"source": "oracle", "tau": self.tau}


def load_source(
    spec: str, tau: float | None = None, names: tuple[str, ...] = SKILLS
) -> SkillSource:
    """The skills of tasks `names`: `shipped`, `oracle` or a library directory. The oracle's
    skills are at `tau` (default: `skills.DEFAULT_TAU`); the shipped ones are found by task and
    tau (the same default); a directory's skills have the tau they were trained at, which `tau`,
    if given, must be."""
    names = check_tasks(tuple(names))
    if spec == "oracle":
        return OracleSkills(names, tau=skills.DEFAULT_TAU if tau is None else tau)
    if spec == "shipped":
        at = skills.DEFAULT_TAU if tau is None else tau
        taus = skills.shipped_taus()
        if not any(math.isclose(at, t) for t in taus):
            raise ValueError(
                f"no skills are shipped at tau {at:g} (they are at tau "
                f"{', '.join(f'{t:g}' for t in taus)}): use --skills oracle --tau {at:g}, or "
                f"skills trained at it (lab train --tau {at:g})"
            )
        at = next(t for t in taus if math.isclose(at, t))
        missing = [name for name in names if name not in skills.shipped(at)]
        if missing:
            raise ValueError(
                f"no {', '.join(missing)} skill is shipped at tau {at:g}; the shipped ones there "
                f"are {', '.join(skills.shipped(at))}"
            )
        return DQNSkills(names, tau=at)
    if not Path(spec).is_dir():
        raise ValueError(f"--skills must be shipped, oracle or a skill directory; got {spec!r}")
    source = DQNSkills(names, library=spec)
    if tau is not None and not math.isclose(source.tau, tau):
        raise ValueError(
            f"the {spec} skills were trained at tau {source.tau:g}, not --tau {tau:g}: use "
            f"--skills oracle --tau {tau:g}, or skills trained at it (lab train --tau {tau:g})"
        )
    return source
