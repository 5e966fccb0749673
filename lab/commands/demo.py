"""`lab demo`: the game and the exact oracle in one screen of text.

Draws a layout, composes the oracle's soft Q of two base tasks by Eq. 9 for a few weights, and
plays the greedy composed agent on that layout in the real env; beside each weight, the exact
mean return of the same agent over many random layouts under the paper's preference (both goal
objects worth +1, the others -1, 0.1 per step).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from lab.commands.settings import MAX_LAYOUTS, MAX_SEED, check_ranges
from lab.env import ENV_ID
from lab.env.game import FREE_INDEX, OBJECTS, SIZE, WALL, parse_task, random_layouts, task_rewards
from lab.oracle.exact import greedy_returns, soft_value_iteration

SYMBOLS = dict(zip(OBJECTS, "PpBbLl", strict=True))


@dataclass(frozen=True)
class DemoSettings:
    """Settings of `lab demo`."""

    seed: int = field(default=0, metadata={"range": (0, MAX_SEED)})
    """seed of the shown layout and of the layouts averaged over"""
    skills: tuple[str, ...] = ("purple_circle", "beige_square")
    """the base tasks composed, each a task name of the game"""
    tau: float = field(default=0.05, metadata={"range": (0.001, 10.0)})
    """entropy temperature of the oracle's soft Q (Eq. 9 uses the same)"""
    layouts: int = field(default=1000, metadata={"range": (1, MAX_LAYOUTS)})
    """random layouts behind each mean return"""

    def __post_init__(self) -> None:
        if len(self.skills) != 2:
            raise ValueError(f"--skills takes two tasks, got {len(self.skills)}: {self.skills}")
        for task in self.skills:
            parse_task(task)
        check_ranges(self)


def board_text(layout: np.ndarray) -> str:
    """The layout as text: # wall, A agent, a letter per object (see the legend)."""
    rows = [["#" if WALL[r, c] else "." for c in range(SIZE)] for r in range(SIZE)]
    for name, cell in zip(OBJECTS, layout[1:], strict=True):
        rows[cell // SIZE][cell % SIZE] = SYMBOLS[name]
    rows[layout[0] // SIZE][layout[0] % SIZE] = "A"
    return "\n".join("".join(row) for row in rows)


def main(settings: DemoSettings) -> None:
    """Show a layout and the composed oracle agent's choices for a few weights."""
    from skills import compose  # here, not above: `lab demo --help` needs no torch

    rng = np.random.default_rng(settings.seed)
    layouts = random_layouts(rng, settings.layouts)
    shown = layouts[:1]
    base_rewards = np.stack([task_rewards(task) for task in settings.skills])
    preference = base_rewards.max(axis=0)  # each skill's goal worth +1, the other objects -1
    base_qs = np.stack([soft_value_iteration(layouts, r, settings.tau).q for r in base_rewards])
    legend = ", ".join(f"{symbol} {name}" for name, symbol in SYMBOLS.items())
    print(f"Layout (seed {settings.seed}); A agent, {legend}:\n{board_text(shown[0])}\n")
    first, second = settings.skills
    print(f"Oracle skills {first} (weight w) and {second} (1 - w), tau {settings.tau}, Eq. 9:")
    header = f"{'w':>5}  {'collects':14} {'steps':>5} {'return':>7}"
    print(f"{header}   mean return, {len(layouts)} layouts")
    env = gym.make(ENV_ID, task="|".join(settings.skills))
    for w in np.linspace(0, 1, 5):
        q = compose(base_qs, [w, 1 - w], settings.tau)
        mean = greedy_returns(q, layouts, preference)[0].mean()
        env.reset(options={"layout": shown[0]})
        total, done, info = 0.0, False, {}
        while not done:
            action = int(q[0, FREE_INDEX[env.unwrapped.state[0]]].argmax())
            _, reward, terminated, truncated, info = env.step(action)
            total, done = total + reward, terminated or truncated
        collected = info["collected"] or "nothing"
        print(f"{w:5.2f}  {collected:14} {info['steps']:5d} {total:7.2f}   {mean:7.4f}")
