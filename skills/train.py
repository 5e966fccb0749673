"""Soft (entropy-regularised) DQN from pixels: learns a skill's Q-function.

The target is the soft Bellman backup with the uniform reference policy (KL form):

    y = r + gamma * (1 - terminated) * V'(s')
    V'(s') = tau * logsumexp(Q'(s', .) / tau) - tau * log |A|

with Q' a target network copied from the online one every `target_update` updates. A truncated
episode bootstraps like any other step: only termination stops the backup. Experience comes
from a batched gymnasium vector env (autoreset in NEXT_STEP mode; the step that starts a new
episode is not a transition and is not stored), acting epsilon-greedily on the online network
(epsilon falls linearly from `epsilon_start` to `epsilon_end`). The loss is Huber's, gradients
are clipped by norm. Everything is seeded: the same seed, settings and thread count give the
same weights on the same machine. The phases of a step and an update are labelled for
`torch.profiler` (`benchmarks/train_speed.py` prints where the time goes).

While training, floats below 1.2e-38 (denormals) count as zero. Adam's first moment of a weight
whose gradient stays zero (a dead unit's) decays by 0.9 per update and reaches that range after
about 700 updates; from then on the CPU's slow path for denormals made every update 18% slower
(19.3 against 16.3 ms in a 60,000-step run). A step that small never moves a weight, and the
weights came out bit-identical with and without the flush after 80,000 steps.
"""

from __future__ import annotations

import math
import numbers
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import asdict, dataclass, fields
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torch.profiler import record_function
from tqdm import tqdm

from skills.library import Skill
from skills.network import Architecture, CellQNetwork
from skills.replay import ReplayBuffer
from skills.threads import use_threads

LOG_EVERY = 5_000
"""Environment steps between two points of the training curves."""
EVALUATE_EVERY = 20_000
"""Environment steps between two calls of `train`'s `evaluate`, by default."""

QValues = Callable[[np.ndarray], np.ndarray]
"""Frames uint8 [B, H, W, C] to Q-values [B, actions] (numpy)."""
Evaluate = Callable[[int, QValues], dict[str, float]]
"""`evaluate(env_step, q)`: scalars about the network as it is at that step (`train`)."""


@dataclass(frozen=True)
class Limit:
    """The values a setting may take: a whole number, or any finite number, in low..high."""

    low: float
    high: float
    whole: bool = True
    above_low: bool = False
    """whether `low` itself is left out"""

    def allows(self, value: object) -> bool:
        kind = numbers.Integral if self.whole else numbers.Real
        if not isinstance(value, kind) or isinstance(value, bool):
            return False
        if not (self.whole or math.isfinite(value)):
            return False
        return (value > self.low if self.above_low else value >= self.low) and value <= self.high

    def __str__(self) -> str:
        if self.whole:
            return f"a whole number in {self.low}..{self.high}"
        if self.above_low:
            return f"a number > {self.low:g} and <= {self.high:g}"
        return f"a number in {self.low:g}..{self.high:g}"


LIMITS = {
    "steps": Limit(1, 10**10),
    "seed": Limit(0, 2**63 - 1),
    "envs": Limit(1, 4096),
    "tau": Limit(1e-6, 1e6, whole=False),
    "gamma": Limit(0.0, 1.0, whole=False, above_low=True),
    "learning_rate": Limit(0.0, 1.0, whole=False, above_low=True),
    "learning_rate_end": Limit(0.0, 1.0, whole=False, above_low=True),
    "batch_size": Limit(1, 65536),
    "buffer_size": Limit(1, 10**8),
    "learning_starts": Limit(0, 10**10),
    "updates_per_step": Limit(1e-6, 1000.0, whole=False),
    "target_update": Limit(1, 10**9),
    "epsilon_start": Limit(0.0, 1.0, whole=False),
    "epsilon_end": Limit(0.0, 1.0, whole=False),
    "epsilon_fraction": Limit(0.0, 1.0, whole=False),
    "max_grad_norm": Limit(0.0, 1e9, whole=False, above_low=True),
    "threads": Limit(1, 256),
}
"""What each `TrainSettings` field may be. The bounds lie far beyond any real use and inside
what float32 training takes: tau within 1e-6..1e6 keeps Q / tau and tau * log(...) finite and
accurate in float32 for every return of the game."""


def check_setting(name: str, value: object, label: str = "") -> None:
    """ValueError, naming `label` (default: `name`), unless `value` is allowed for the
    `TrainSettings` field `name`."""
    limit = LIMITS[name]
    if not limit.allows(value):
        shown = value if isinstance(value, int | float) else repr(value)
        raise ValueError(f"{label or name} must be {limit}, got {shown}")


@dataclass(frozen=True)
class TrainSettings:
    """Hyperparameters of soft DQN; all are stored with the trained skill.

    Every field is checked on construction (`LIMITS`), and so is that training makes at least
    one update; anything else raises ValueError naming the value and what is allowed.
    """

    steps: int = 400_000
    """environment steps in all (summed over the batched envs)"""
    seed: int = 0
    """seed of the envs, the network initialisation, exploration and replay sampling"""
    envs: int = 32
    """games stepped together"""
    tau: float = 0.05
    """entropy temperature of the soft backup"""
    gamma: float = 1.0
    """discount; 1 makes Eq. 9 composition exact"""
    learning_rate: float = 1e-3
    """Adam step size at the first update"""
    learning_rate_end: float = 1e-4
    """Adam step size at the last step: it falls linearly from `learning_rate` (a constant
    1e-3 left one run of seed 0 with its TD loss high to the end and 310 greedy loops in 2,000
    layouts)"""
    batch_size: int = 128
    """transitions per update"""
    buffer_size: int = 1_000_000
    """transitions the replay memory keeps"""
    learning_starts: int = 10_000
    """environment steps taken before the first update"""
    updates_per_step: float = 2.0
    """updates per batched env step (fractions accumulate); 1 left a few greedy loops"""
    target_update: int = 200
    """updates between copies of the online network into the target network"""
    epsilon_start: float = 1.0
    """exploration rate at the first step"""
    epsilon_end: float = 0.1
    """exploration rate after the decay (0.05 left greedy loops, a move into a wall chosen over
    and over, in 1 to 3 of 2,000 unseen layouts in three runs of four: too few of those moves
    were ever tried late in training)"""
    epsilon_fraction: float = 0.3
    """fraction of `steps` over which epsilon decays linearly"""
    max_grad_norm: float = 10.0
    """gradient clipping norm"""
    threads: int = 1
    """torch threads; 1 stays fast when another process is busy"""

    def __post_init__(self) -> None:
        for field in fields(self):
            value = getattr(self, field.name)
            check_setting(field.name, value)
            plain = int(value) if LIMITS[field.name].whole else float(value)
            object.__setattr__(self, field.name, plain)  # numpy numbers as Python's, for JSON
        learning = self.batched_steps - max(1, -(-self.learning_starts // self.envs)) + 1
        if learning < 1:
            raise ValueError(
                f"steps ({self.steps}) end before learning_starts ({self.learning_starts}), the "
                "environment steps taken before the first update: training would make no update"
            )
        credit, waited = 0.0, 0
        while credit < 1 and waited < learning:  # as the training loop counts, float for float
            credit += self.updates_per_step
            waited += 1
        if credit < 1:
            raise ValueError(
                f"updates_per_step ({self.updates_per_step}) makes no update in the {learning} "
                f"batched steps after learning_starts ({self.learning_starts}): training would "
                "make no update"
            )

    @property
    def batched_steps(self) -> int:
        """Steps of the batched env in all: `steps` / `envs`, rounded up."""
        return -(-self.steps // self.envs)

    def learning_rate_at(self, step: int) -> float:
        progress = min(step / self.steps, 1.0)
        return self.learning_rate + progress * (self.learning_rate_end - self.learning_rate)

    def epsilon(self, step: int) -> float:
        decay = max(self.epsilon_fraction * self.steps, 1.0)
        progress = min(step / decay, 1.0)
        return self.epsilon_start + progress * (self.epsilon_end - self.epsilon_start)


def soft_target(q_next: torch.Tensor, tau: float) -> torch.Tensor:
    """V'(s') = tau * logsumexp(Q' / tau) - tau * log |A|, over the last axis."""
    return tau * (torch.logsumexp(q_next / tau, dim=-1) - math.log(q_next.shape[-1]))


def train(
    make_env: Callable[[int], gym.vector.VectorEnv],
    settings: TrainSettings,
    metadata: dict[str, Any] | None = None,
    architecture: Architecture | None = None,
    progress: bool = True,
    log: Callable[[int, dict[str, float]], None] | None = None,
    flush_denormals: bool = True,
    evaluate: Evaluate | None = None,
    evaluate_every: int = EVALUATE_EVERY,
) -> Skill:
    """Learn a skill on the vector env `make_env(settings.envs)` and return it.

    `metadata` (e.g. the task) is stored with the skill beside the settings and training record.
    `log(env_step, scalars)` is called with the training curves when given: every LOG_EVERY env
    steps once updates have begun, and at each evaluation. `flush_denormals` False keeps
    denormal floats (slower, the same weights; for benchmarks).

    `evaluate(env_step, q)`, when given, is called every `evaluate_every` env steps once updates
    have begun, and at the last step; `q` gives the online network's Q-values of frames as they
    are at that step (no gradient, the network's mode and state left as they were). The scalars
    it returns go to `log` with that step's curves. It sees nothing of training's generators, so
    the weights are those of the same training without it; its time is left out of
    steps_per_second.
    """
    if evaluate is not None and (
        not isinstance(evaluate_every, numbers.Integral)
        or isinstance(evaluate_every, bool)
        or evaluate_every < 1
    ):
        raise ValueError(f"evaluate_every must be a whole number >= 1, got {evaluate_every!r}")
    flushed = denormals_flushed() if flush_denormals else nullcontext()
    with use_threads(settings.threads), flushed:
        return _train(
            make_env,
            settings,
            dict(metadata or {}),
            architecture or Architecture(),
            progress,
            log,
            evaluate,
            int(evaluate_every),
        )


@contextmanager
def denormals_flushed() -> Iterator[None]:
    """Run the block with denormal floats flushed to zero (see the module's docstring), then
    flush them no more: torch has no getter for the flag, and off is its default."""
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


class Experience:
    """Steps a batched env and remembers its transitions in a replay buffer.

    An env with `state`, `tiles` and `tile_map` (see `CellQNetwork.from_tiles`) is remembered by
    its compact states and read through its tiles; any other by its frames. The step after an
    episode ended only starts the next episode (NEXT_STEP autoreset): it is not a transition and
    is not stored. `terminated` is stored as the env reports it, so a truncated episode's last
    transition bootstraps.
    """

    def __init__(self, env: gym.vector.VectorEnv, capacity: int, seed: int) -> None:
        self.env = env
        self.tiled = all(hasattr(env, name) for name in ("state", "tiles", "tile_map"))
        self.tiles = torch.from_numpy(np.asarray(env.tiles)) if self.tiled else None
        self.obs, _ = env.reset(seed=seed)
        self.state = self._state()
        self.memory = ReplayBuffer(capacity, self.state.shape[1:], self.state.dtype)
        self.ended = np.zeros(env.num_envs, dtype=bool)
        self.returns = np.zeros(env.num_envs)
        self.finished: deque[float] = deque(maxlen=100)
        """The returns of the last 100 episodes that ended."""

    def _state(self) -> np.ndarray:
        return self.env.state if self.tiled else np.asarray(self.obs)

    def q(self, network: CellQNetwork, states: np.ndarray) -> torch.Tensor:
        """The network's Q-values [B, actions] of remembered states (or frames) [B, ...]."""
        if self.tiled:
            return network.from_tiles(torch.from_numpy(self.env.tile_map(states)), self.tiles)
        return network(torch.from_numpy(states))

    def step(self, actions: np.ndarray) -> None:
        """One step of every game; its transitions go to memory."""
        self.obs, rewards, terminated, truncated, _ = self.env.step(actions)
        next_state = self._state()
        kept = ~self.ended
        self.memory.add(
            self.state[kept], actions[kept], rewards[kept], terminated[kept], next_state[kept]
        )
        self.returns[kept] += rewards[kept]
        self.ended = terminated | truncated
        self.finished.extend(self.returns[self.ended].tolist())
        self.returns[self.ended] = 0.0
        self.state = next_state

    def mean_return(self) -> float:
        return float(np.mean(self.finished)) if self.finished else float("nan")


def _train(
    make_env, settings, metadata, architecture, progress, log, evaluate, evaluate_every
) -> Skill:
    torch.manual_seed(settings.seed)
    rng = np.random.default_rng(settings.seed)
    # The memory never holds more than training stores, so it need never be larger.
    capacity = min(settings.buffer_size, settings.batched_steps * settings.envs)
    experience = Experience(make_env(settings.envs), capacity, settings.seed)
    online = CellQNetwork(architecture)
    target = CellQNetwork(architecture)
    target.load_state_dict(online.state_dict())
    optimiser = torch.optim.Adam(online.parameters(), lr=settings.learning_rate, fused=True)

    def q_values(frames: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return online(torch.from_numpy(np.ascontiguousarray(frames))).numpy()

    updates, credit, loss_value = 0, 0.0, float("nan")
    start, evaluating = time.perf_counter(), 0.0
    bar = tqdm(total=settings.steps, disable=not progress, unit="step", smoothing=0.05)
    step, next_log, next_evaluate = 0, LOG_EVERY, evaluate_every
    while step < settings.steps:
        with torch.no_grad(), record_function("act"):
            greedy = experience.q(online, experience.state).argmax(dim=1).numpy()
        explore = rng.random(settings.envs) < settings.epsilon(step)
        actions = np.where(explore, rng.integers(0, architecture.actions, settings.envs), greedy)
        with record_function("step games"):
            experience.step(actions)
        step += settings.envs
        bar.update(settings.envs)

        if step >= settings.learning_starts:
            for group in optimiser.param_groups:
                group["lr"] = settings.learning_rate_at(step)
            credit += settings.updates_per_step
            while credit >= 1:
                credit -= 1
                loss_value = _update(online, target, optimiser, experience, rng, settings)
                updates += 1
                if updates % settings.target_update == 0:
                    target.load_state_dict(online.state_dict())
        log_due = step >= next_log
        evaluate_due = evaluate is not None and (step >= next_evaluate or step >= settings.steps)
        if (log_due or evaluate_due) and updates:
            if log_due:
                next_log += LOG_EVERY
            scalars = {
                "episode_return": experience.mean_return(),
                "loss": loss_value,
                "epsilon": settings.epsilon(step),
                "steps_per_second": step / (time.perf_counter() - start - evaluating),
            }
            if evaluate_due:
                while next_evaluate <= step:
                    next_evaluate += evaluate_every
                began = time.perf_counter()
                scalars.update(evaluate(step, q_values))
                evaluating += time.perf_counter() - began
            bar.set_postfix(
                ret=f"{scalars['episode_return']:.3f}", loss=f"{loss_value:.4f}", refresh=False
            )
            if log:
                log(step, scalars)
    bar.close()
    record = {
        "settings": asdict(settings),
        "updates": updates,
        "env_steps": step,
        "wall_seconds": round(time.perf_counter() - start, 1),
        "final_episode_return": experience.mean_return(),
    }
    online.eval()
    metadata.update(tau=settings.tau, gamma=settings.gamma, training=record)
    return Skill(online, metadata)


def _update(
    online: CellQNetwork,
    target: CellQNetwork,
    optimiser: torch.optim.Optimizer,
    experience: Experience,
    rng: np.random.Generator,
    settings: TrainSettings,
) -> float:
    with record_function("update: sample"):
        batch = experience.memory.sample(settings.batch_size, rng)
    with torch.no_grad(), record_function("update: target network"):
        value = soft_target(experience.q(target, batch.next_observations), settings.tau)
        keep = torch.from_numpy(~batch.terminated).float()
        y = torch.from_numpy(batch.rewards) + settings.gamma * keep * value
    with record_function("update: online network"):
        q = experience.q(online, batch.observations)
        q = q.gather(1, torch.from_numpy(batch.actions)[:, None])[:, 0]
        loss = nn.functional.smooth_l1_loss(q, y)
    with record_function("update: backward"):
        optimiser.zero_grad()
        loss.backward()
    with record_function("update: clip and Adam"):
        nn.utils.clip_grad_norm_(online.parameters(), settings.max_grad_norm)
        optimiser.step()
    return loss.item()
