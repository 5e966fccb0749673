"""`lab train`: learn a skill from pixels with soft DQN, score it against the oracle, save it.

    lab train --task purple_circle [--steps N] [--seed S] [--out DIR] [--force]

The skill is written as DIR/TASK.safetensors + DIR/TASK.json; its metadata holds the exact
command that made it and its evaluation on `--eval-layouts` random layouts drawn from a seed
(10**6 + seed) that training never uses. Every setting is checked before anything runs. An
existing skill is overwritten only with `--force`; one training at a time writes a skill (the
lock DIR/TASK.lock while it runs). Ctrl-C stops it with one line and exit status 130, having
saved nothing (or, once the files are written, the whole skill).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import skills
from lab.commands.outputs import check_new, writing
from lab.commands.settings import (
    MAX_LAYOUTS,
    MAX_SEED,
    MAX_STEPS,
    check_ranges,
    command_line,
    flag,
)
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
from skills.library import deferred_interrupts
from skills.train import LIMITS

EVAL_SEED_OFFSET = 10**6
SHARED = ("steps", "envs", "tau", "updates_per_step", "epsilon_end", "threads")
"""The settings passed on to `skills.TrainSettings`."""


def shared(name: str) -> Any:
    """A field passed on to `skills.TrainSettings`: its default and its range there (every such
    range includes both its ends; `hyperparameters` checks by the rules there again)."""
    limit = LIMITS[name]
    default = getattr(skills.TrainSettings, name)
    return field(default=default, metadata={"range": (limit.low, limit.high)})


@dataclass(frozen=True)
class TrainSettings:
    """Settings of `lab train`."""

    task: str = "purple_circle"
    """the skill's goal objects, e.g. purple_circle or purple_circle|beige_square"""
    steps: int = shared("steps")
    """environment steps of training (the first 10000 only explore: updates start after them)"""
    seed: int = field(default=0, metadata={"range": (0, MAX_SEED)})
    """seed of everything random in training"""
    out: str = "library"
    """directory the skill is written to (as TASK.safetensors and TASK.json)"""
    force: bool = False
    """overwrite the skill (and the --record file) if it exists"""
    episode_steps: int = field(default=100, metadata={"range": (1, MAX_STEPS)})
    """step limit of training episodes (truncation bootstraps, so it only varies the layouts)"""
    envs: int = shared("envs")
    """games stepped together"""
    tau: float = shared("tau")
    """entropy temperature"""
    updates_per_step: float = shared("updates_per_step")
    """gradient updates per batched env step"""
    epsilon_end: float = shared("epsilon_end")
    """exploration rate after its linear decay over the first three tenths of the steps"""
    threads: int = shared("threads")
    """torch threads (1 is robust on a busy machine)"""
    eval_layouts: int = field(default=2000, metadata={"range": (1, MAX_LAYOUTS)})
    """random layouts of the evaluation after training"""
    record: str = ""
    """if set, an .rrd file the training curves are logged to"""
    progress: bool = True
    """show a progress bar"""

    def __post_init__(self) -> None:
        parse_task(self.task)
        check_ranges(self)
        for name in ("out", "record"):
            if not isinstance(getattr(self, name), str):
                raise ValueError(f"{flag(name)} must be a path, got {getattr(self, name)!r}")
        if not self.out:
            raise ValueError("--out must name a directory, got ''")
        for name in ("force", "progress"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{flag(name)} must be true or false, got {getattr(self, name)!r}")
        try:  # what they make together: training that makes at least one update
            self.hyperparameters()
        except ValueError as error:
            raise ValueError(
                f"--steps {self.steps}, --envs {self.envs} and --updates-per-step "
                f"{self.updates_per_step}: {error}"
            ) from None

    def hyperparameters(self) -> skills.TrainSettings:
        """The soft DQN settings of this training."""
        return skills.TrainSettings(
            seed=self.seed, **{name: getattr(self, name) for name in SHARED}
        )

    def command(self) -> str:
        """The command line that reproduces this training."""
        left_out = ("out", "force", "record", "progress", "eval_layouts")
        return command_line("train", self, leave_out=left_out)


def main(settings: TrainSettings) -> None:
    """Learn a skill from pixels with soft DQN and add it to a library."""
    task = "|".join(parse_task(settings.task))
    base = Path(settings.out) / task
    files = [base.with_name(f"{task}{suffix}") for suffix in (".safetensors", ".json")]
    if settings.record:
        check_file(Path(settings.record), "--record")
    made = make_directory(Path(settings.out))
    saved: Path | None = None
    try:
        with writing(base):
            for path in files:
                check_new(path, settings.force)
            if settings.record:
                check_new(settings.record, settings.force, "--record")
            skill = learn(settings, task)
            with deferred_interrupts():  # written whole, then any Ctrl-C meanwhile is told
                saved = skills.save(skill, base)
        record, scores = skill.metadata["training"], skill.metadata["evaluation"]
        print(
            f"{task}: {record['env_steps']} env steps, {record['updates']} updates in "
            f"{record['wall_seconds']:.0f} s; greedy success {scores['success_rate']:.1%} "
            f"({scores['loops']} loops in {scores['layouts']} layouts), mean "
            f"return {scores['mean_return']:.4f} ({scores['return_ratio']:.1%} of optimal "
            f"{scores['optimal_mean_return']:.4f}), mean |Q - Q*| {scores['mean_abs_q_error']:.4f}"
        )
        print(f"wrote {saved}")
    except KeyboardInterrupt:
        if saved is None:
            remove_empty(made)
        said = f" after writing {saved}" if saved else f": nothing was saved to {settings.out}"
        below_the_bar = "\n" if settings.progress else ""
        print(f"{below_the_bar}stopped by Ctrl-C{said}", flush=True)
        raise SystemExit(130) from None
    except BaseException:
        remove_empty(made)
        raise


def learn(settings: TrainSettings, task: str) -> skills.Skill:
    """Train the skill of `task` and score it; its metadata holds all but the file's checksum."""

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
    hyperparameters = settings.hyperparameters()
    skill = skills.train(make_env, hyperparameters, metadata, progress=settings.progress, log=log)
    eval_rng = np.random.default_rng(EVAL_SEED_OFFSET + settings.seed)
    layouts = random_layouts(eval_rng, settings.eval_layouts)
    with skills.use_threads(settings.threads):
        scores = evaluate_skill(
            lambda frames: skill.q(frames).numpy(), task, skill.tau, skill.gamma, layouts
        )
    skill.metadata["evaluation"] = scores
    return skill


def existing_ancestor(path: Path) -> Path:
    """`path` itself or its nearest ancestor that exists."""
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def check_file(path: Path, option: str) -> None:
    """ValueError unless a file can be made at `path`: not a directory, nor under a file."""
    if path.is_dir():
        raise ValueError(f"{option} {path} is a directory; give a file")
    found = existing_ancestor(path.parent)
    if not found.is_dir():
        raise ValueError(f"{option} {path} cannot be made: {found} is a file, not a directory")


def make_directory(directory: Path) -> list[Path]:
    """Make `directory` and its missing parents (ValueError, naming it, where that cannot be
    done); returns those it made, deepest first."""
    found = existing_ancestor(directory)
    if not found.is_dir():
        where = "is a file" if found == directory else f"is under {found}, a file"
        raise ValueError(f"--out {directory} {where}: give a directory")
    made = [parent for parent in (directory, *directory.parents) if not parent.exists()]
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(f"--out {directory} cannot be made: {error.strerror}") from None
    return made


def remove_empty(directories: list[Path]) -> None:
    """Remove those of `directories` (deepest first) that are empty."""
    for directory in directories:
        try:
            directory.rmdir()
        except OSError:
            return
