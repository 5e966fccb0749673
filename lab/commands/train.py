"""`lab train`: learn a skill from pixels with soft DQN, score it against the oracle, save it.

    lab train --task purple_circle [--steps N] [--seed S] [--out DIR] [--force]
              [--record FILE | --no-record] [--connect [URL] | --spawn | --serve]

The skill is written as DIR/TASK.safetensors + DIR/TASK.json; its metadata holds the exact
command that made it and its evaluation on `--eval-layouts` random layouts drawn from a seed
(10**6 + seed) that training never uses. Every setting is checked before anything runs. An
existing skill is overwritten only with `--force`; one training at a time writes a skill (the
lock DIR/TASK.lock while it runs). Ctrl-C stops it with one line and exit status 130, having
saved nothing (or, once the files are written, the whole skill).

Training is recorded for Rerun (`lab.record.training`) to recordings/train-TASK.rrd (TASK's
objects joined by +), or to `--record FILE`; `--no-record` records nothing. An existing
recording is overwritten only with `--force`, and one stopped by Ctrl-C keeps what it had. The
recording holds the training curves (return, loss, epsilon, steps/s) and, every `--eval-every`
env steps and at the end, the greedy policy's success, return and |Q - Q*| on the first
`--curve-layouts` of those held-out layouts (episodes cut at CURVE_STEPS), with the frames of
its episode from the first of them. The evaluation reads the network and nothing else: the
weights are those of the same training unrecorded. `--connect`, `--spawn` or `--serve` stream
the recording to a viewer as it is written (`lab.record.live`).
"""

from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import lab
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
from lab.oracle.evaluate import QFunction, evaluate_skill, greedy_episode
from lab.record.live import LIVE_FIELDS, Live, LiveSettings
from lab.record.training import TrainingRecording, file_name
from skills.library import deferred_interrupts
from skills.train import EVALUATE_EVERY, LIMITS, Evaluate

EVAL_SEED_OFFSET = 10**6
CURVE_STEPS = 100
"""The step limit of the greedy episodes of the evaluations during training: above LOOP_STEPS,
so their successes and loops are those the final evaluation's 1000 steps give, and a loop costs
a tenth as much (its return is -10, not -100)."""
SHARED = ("steps", "envs", "tau", "updates_per_step", "epsilon_end", "threads")
"""The settings passed on to `skills.TrainSettings`."""


def shared(name: str) -> Any:
    """A field passed on to `skills.TrainSettings`: its default and its range there (every such
    range includes both its ends; `hyperparameters` checks by the rules there again)."""
    limit = LIMITS[name]
    default = getattr(skills.TrainSettings, name)
    return field(default=default, metadata={"range": (limit.low, limit.high)})


@dataclass(frozen=True)
class TrainSettings(LiveSettings):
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
    """overwrite the skill and the training recording if they exist"""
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
    record: str = field(default="", metadata={"metavar": "FILE"})
    """the .rrd file the training is recorded to (default: recordings/train-TASK.rrd)"""
    recording: bool = True
    """record the training (--no-recording, or --no-record for short: record nothing)"""
    eval_every: int = field(default=EVALUATE_EVERY, metadata={"range": (1, LIMITS["steps"].high)})
    """env steps between the recorded greedy evaluations during training (one more at the end)"""
    curve_layouts: int = field(default=50, metadata={"range": (1, MAX_LAYOUTS)})
    """held-out layouts of each evaluation during training (the first of --eval-layouts' draw)"""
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
        for name in ("force", "progress", "recording"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{flag(name)} must be true or false, got {getattr(self, name)!r}")
        self.check_live()
        if not self.recording and self.record:
            raise ValueError(f"--record {self.record} and --no-record: choose one")
        if not self.recording and self.streaming():
            raise ValueError(
                f"{self.streaming()[0]} streams the training's recording: drop --no-record"
            )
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
        """The command line that reproduces this training (what only watches it left out)."""
        watching = ("record", "recording", "eval_every", "curve_layouts", *LIVE_FIELDS)
        left_out = ("out", "force", "progress", "eval_layouts", *watching)
        return command_line("train", self, leave_out=left_out)

    def record_path(self) -> Path | None:
        """Where the training is recorded (None: --no-record)."""
        if not self.recording:
            return None
        return Path(self.record or f"recordings/train-{file_name(self.task)}.rrd")


def main(settings: TrainSettings) -> None:
    """Learn a skill with soft DQN, recorded, and add it to a library; with --serve, serve the
    recording until Ctrl-C."""
    task = "|".join(parse_task(settings.task))
    base = Path(settings.out) / task
    files = [base.with_name(f"{task}{suffix}") for suffix in (".safetensors", ".json")]
    record = settings.record_path()
    if record:
        check_file(record, "--record")
    made = make_directory(Path(settings.out))
    made_for_record = [parent for parent in record.parents if not parent.exists()] if record else []
    saved: Path | None = None
    recorded = False
    try:
        with Live(settings) as live:
            with writing(base), writing(record) if record else nullcontext():
                for path in files:
                    check_new(path, settings.force)
                if record:
                    check_new(record, settings.force, "--record")
                live.start()
                with open_recording(settings, task, record, live) as recording:
                    recorded = recording is not None
                    skill = learn(settings, task, recording)
                    with deferred_interrupts():  # written whole, then a Ctrl-C meanwhile is told
                        saved = skills.save(skill, base)
            summarise(skill, task, saved, record)
            live.hold()
    except KeyboardInterrupt:
        if saved is None:
            remove_empty(made)
        remove_empty(made_for_record)
        said = f" after writing {saved}" if saved else f": nothing was saved to {settings.out}"
        if recorded:
            said += f"; the training so far is recorded in {record}"
        below_the_bar = "\n" if settings.progress else ""
        print(f"{below_the_bar}stopped by Ctrl-C{said}", flush=True)
        raise SystemExit(130) from None
    except BaseException:
        remove_empty(made)
        remove_empty(made_for_record)
        raise


def summarise(skill: skills.Skill, task: str, saved: Path, record: Path | None) -> None:
    """Print what training made, how good it is and where it went."""
    done, scores = skill.metadata["training"], skill.metadata["evaluation"]
    print(
        f"{task}: {done['env_steps']} env steps, {done['updates']} updates in "
        f"{done['wall_seconds']:.0f} s; greedy success {scores['success_rate']:.1%} "
        f"({scores['loops']} loops in {scores['layouts']} layouts), mean "
        f"return {scores['mean_return']:.4f} ({scores['return_ratio']:.1%} of optimal "
        f"{scores['optimal_mean_return']:.4f}), mean |Q - Q*| {scores['mean_abs_q_error']:.4f}"
    )
    print(f"wrote {saved}")
    if record:
        print(f"recording: {record}\nview it:   lab replay {record}")


def open_recording(
    settings: TrainSettings, task: str, record: Path | None, live: Live
) -> AbstractContextManager[TrainingRecording | None]:
    """The recording of this training at `record`, streamed as `live` says (None: no
    recording), as a context manager that closes it."""
    if record is None:
        return nullcontext()
    config = {
        "command": settings.command(),
        "task": task,
        "settings": asdict(settings),
        "hyperparameters": asdict(settings.hyperparameters()),
        "held_out": {
            "seed": EVAL_SEED_OFFSET + settings.seed,
            "curve_layouts": settings.curve_layouts,
            "curve_steps": CURVE_STEPS,
            "eval_layouts": settings.eval_layouts,
        },
        "versions": lab.versions(),
    }
    return TrainingRecording(record, task, config, live.url)


def learn(
    settings: TrainSettings, task: str, recording: TrainingRecording | None = None
) -> skills.Skill:
    """Train the skill of `task` and score it, recorded to `recording` unless None; its
    metadata holds all but the file's checksum."""

    def make_env(n: int) -> gym.vector.VectorEnv:
        return gym.make_vec(ENV_ID, num_envs=n, task=task, max_steps=settings.episode_steps)

    metadata = {
        "task": task,
        "env": {"id": ENV_ID, "episode_steps": settings.episode_steps},
        "reward": {"step": STEP_REWARD, "goal": GOAL_REWARD, "other": OTHER_REWARD},
        "observation": {"shape": list(FRAME_SHAPE), "dtype": "uint8"},
        "command": settings.command(),
    }
    hyperparameters = settings.hyperparameters()
    watch: dict[str, Any] = {}
    if recording:
        layouts = held_out_layouts(settings.seed, settings.curve_layouts)
        watch = {
            "log": recording.log,
            "evaluate": held_out_curves(recording, task, hyperparameters, layouts),
            "evaluate_every": settings.eval_every,
        }
    skill = skills.train(make_env, hyperparameters, metadata, progress=settings.progress, **watch)
    layouts = held_out_layouts(settings.seed, settings.eval_layouts)
    with skills.use_threads(settings.threads):
        scores = evaluate_skill(
            lambda frames: skill.q(frames).numpy(), task, skill.tau, skill.gamma, layouts
        )
    skill.metadata["evaluation"] = scores
    if recording:
        recording.evaluation(scores)
    return skill


def held_out_layouts(seed: int, n: int) -> np.ndarray:
    """The first `n` layouts [n, 7] of the evaluation of the training of seed `seed`, drawn from
    a seed training never uses (EVAL_SEED_OFFSET + seed)."""
    return random_layouts(np.random.default_rng(EVAL_SEED_OFFSET + seed), n)


def held_out_curves(
    recording: TrainingRecording,
    task: str,
    hyperparameters: skills.TrainSettings,
    layouts: np.ndarray,
) -> Evaluate:
    """`skills.train`'s `evaluate`: the greedy policy's scores on `layouts` (episodes cut at
    CURVE_STEPS), and its episode from the first of them recorded."""
    tau, gamma = hyperparameters.tau, hyperparameters.gamma

    def evaluate(env_step: int, q: QFunction) -> dict[str, float]:
        scores = evaluate_skill(q, task, tau, gamma, layouts, len(layouts), CURVE_STEPS)
        recording.episode(env_step, greedy_episode(q, layouts[0], task, CURVE_STEPS))
        return {
            "greedy_success": scores["success_rate"],
            "greedy_return": scores["mean_return"],
            "optimal_return": scores["optimal_mean_return"],
            "q_error": scores["mean_abs_q_error"],
        }

    return evaluate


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
