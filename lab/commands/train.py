"""`lab train`: learn a skill from pixels with soft DQN, score it against the oracle, save it.

    lab train --task purple_circle [--steps N] [--seed S] [--out DIR]

The skill is written as DIR/TASK.safetensors + DIR/TASK.json; its metadata holds the exact
command that made it and its evaluation on `--eval-layouts` random layouts drawn from a seed
(10**6 + seed) that training never uses.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

import skills
from lab.commands.settings import command_line
from lab.env import ENV_ID
from lab.env.game import (
    FRAME_SHAPE,
    GOAL_REWARD,
    OTHER_REWARD,
    STEP_REWARD,
    parse_task,
    random_layouts,
)
from lab.oracle.evaluate import evaluate_skill
from lab.record.writer import training_curves

EVAL_SEED_OFFSET = 10**6


@dataclass(frozen=True)
class TrainSettings:
    """Settings of `lab train`."""

    task: str = "purple_circle"
    """the skill's goal objects, e.g. purple_circle or purple_circle|beige_square"""
    steps: int = skills.TrainSettings.steps
    """environment steps of training"""
    seed: int = 0
    """seed of everything random in training"""
    out: str = "library"
    """directory the skill is written to (as TASK.safetensors and TASK.json)"""
    episode_steps: int = 100
    """step limit of training episodes (truncation bootstraps, so it only varies the layouts)"""
    envs: int = skills.TrainSettings.envs
    """games stepped together"""
    tau: float = skills.TrainSettings.tau
    """entropy temperature"""
    updates_per_step: float = skills.TrainSettings.updates_per_step
    """gradient updates per batched env step"""
    threads: int = skills.TrainSettings.threads
    """torch threads (1 is robust on a busy machine)"""
    eval_layouts: int = 1000
    """random layouts of the evaluation after training"""
    record: str = ""
    """if set, an .rrd file the training curves are logged to"""
    progress: bool = True
    """show a progress bar"""

    def __post_init__(self) -> None:
        parse_task(self.task)
        if self.eval_layouts < 1:
            raise ValueError(f"--eval-layouts must be >= 1, got {self.eval_layouts}")
        if self.episode_steps < 1:
            raise ValueError(f"--episode-steps must be >= 1, got {self.episode_steps}")

    def command(self) -> str:
        """The command line that reproduces this training."""
        return command_line("train", self, leave_out=("out", "record", "progress", "eval_layouts"))


def main(settings: TrainSettings) -> None:
    """Learn a skill from pixels with soft DQN and add it to a library."""
    hyperparameters = skills.TrainSettings(
        steps=settings.steps,
        seed=settings.seed,
        envs=settings.envs,
        tau=settings.tau,
        updates_per_step=settings.updates_per_step,
        threads=settings.threads,
    )
    task = "|".join(parse_task(settings.task))

    def make_env(n: int) -> gym.vector.VectorEnv:
        return gym.make_vec(ENV_ID, num_envs=n, task=task, max_steps=settings.episode_steps)

    metadata = {
        "task": task,
        "env": {"id": ENV_ID, "episode_steps": settings.episode_steps},
        "reward": {"step": STEP_REWARD, "goal": GOAL_REWARD, "other": OTHER_REWARD},
        "observation": {"shape": list(FRAME_SHAPE), "dtype": "uint8"},
        "command": settings.command(),
    }
    log = training_curves(settings.record, task) if settings.record else None
    skill = skills.train(make_env, hyperparameters, metadata, progress=settings.progress, log=log)
    eval_rng = np.random.default_rng(EVAL_SEED_OFFSET + settings.seed)
    layouts = random_layouts(eval_rng, settings.eval_layouts)
    with skills.use_threads(settings.threads):
        scores = evaluate_skill(
            lambda frames: skill.q(frames).numpy(), task, skill.tau, skill.gamma, layouts
        )
    skill.metadata["evaluation"] = scores
    path = skills.save(skill, Path(settings.out) / task)
    record = skill.metadata["training"]
    print(
        f"{task}: {record['env_steps']} env steps, {record['updates']} updates in "
        f"{record['wall_seconds']:.0f} s; greedy success {scores['success_rate']:.1%}, mean return "
        f"{scores['mean_return']:.4f} ({scores['return_ratio']:.1%} of optimal "
        f"{scores['optimal_mean_return']:.4f}), mean |Q - Q*| {scores['mean_abs_q_error']:.4f}"
    )
    print(f"wrote {path}")
