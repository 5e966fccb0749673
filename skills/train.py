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
same weights on the same machine.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from skills.library import Skill
from skills.network import Architecture, CellQNetwork
from skills.replay import ReplayBuffer
from skills.threads import use_threads

LOG_EVERY = 5_000
"""Environment steps between two points of the training curves."""


@dataclass(frozen=True)
class TrainSettings:
    """Hyperparameters of soft DQN; all are stored with the trained skill."""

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
    """Adam step size"""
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
    epsilon_end: float = 0.05
    """exploration rate after the decay"""
    epsilon_fraction: float = 0.3
    """fraction of `steps` over which epsilon decays linearly"""
    max_grad_norm: float = 10.0
    """gradient clipping norm"""
    threads: int = 1
    """torch threads; 1 stays fast when another process is busy"""

    def __post_init__(self) -> None:
        positive = ("steps", "envs", "batch_size", "buffer_size", "target_update", "threads")
        for name in positive:
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not self.tau > 0:
            raise ValueError(f"tau must be > 0, got {self.tau}")
        if not 0 < self.gamma <= 1:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")
        for name in ("epsilon_start", "epsilon_end", "epsilon_fraction"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")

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
) -> Skill:
    """Learn a skill on the vector env `make_env(settings.envs)`; returns it, untrained on none.

    `metadata` (e.g. the task) is stored with the skill beside the settings and training record.
    `log(env_step, scalars)` is called with the training curves when given.
    """
    with use_threads(settings.threads):
        return _train(
            make_env, settings, dict(metadata or {}), architecture or Architecture(), progress, log
        )


class Experience:
    """Steps a batched env and remembers its transitions in a replay buffer.

    The env's compact states are remembered when it has `state` and `draw`, else its frames.
    The step after an episode ended only starts the next episode (NEXT_STEP autoreset): it is
    not a transition and is not stored. `terminated` is stored as the env reports it, so a
    truncated episode's last transition bootstraps.
    """

    def __init__(self, env: gym.vector.VectorEnv, capacity: int, seed: int) -> None:
        self.env = env
        self.compact = hasattr(env, "state") and hasattr(env, "draw")
        self.draw = env.draw if self.compact else np.asarray
        self.obs, _ = env.reset(seed=seed)
        self.state = self._state()
        self.memory = ReplayBuffer(capacity, self.state.shape[1:], self.state.dtype)
        self.ended = np.zeros(env.num_envs, dtype=bool)
        self.returns = np.zeros(env.num_envs)
        self.finished: deque[float] = deque(maxlen=100)
        """The returns of the last 100 episodes that ended."""

    def _state(self) -> np.ndarray:
        return self.env.state if self.compact else np.asarray(self.obs)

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


def _train(make_env, settings, metadata, architecture, progress, log) -> Skill:
    torch.manual_seed(settings.seed)
    rng = np.random.default_rng(settings.seed)
    experience = Experience(make_env(settings.envs), settings.buffer_size, settings.seed)
    online = CellQNetwork(architecture)
    target = CellQNetwork(architecture)
    target.load_state_dict(online.state_dict())
    optimiser = torch.optim.Adam(online.parameters(), lr=settings.learning_rate, fused=True)

    updates, credit, loss_value = 0, 0.0, float("nan")
    start = time.perf_counter()
    bar = tqdm(total=settings.steps, disable=not progress, unit="step", smoothing=0.05)
    step, next_log = 0, LOG_EVERY
    while step < settings.steps:
        with torch.no_grad():
            greedy = online(torch.from_numpy(np.asarray(experience.obs))).argmax(dim=1).numpy()
        explore = rng.random(settings.envs) < settings.epsilon(step)
        actions = np.where(explore, rng.integers(0, architecture.actions, settings.envs), greedy)
        experience.step(actions)
        step += settings.envs
        bar.update(settings.envs)

        if step >= settings.learning_starts:
            credit += settings.updates_per_step
            while credit >= 1:
                credit -= 1
                loss_value = _update(online, target, optimiser, experience, rng, settings)
                updates += 1
                if updates % settings.target_update == 0:
                    target.load_state_dict(online.state_dict())
        if step >= next_log and updates:
            next_log += LOG_EVERY
            scalars = {
                "episode_return": experience.mean_return(),
                "loss": loss_value,
                "epsilon": settings.epsilon(step),
                "steps_per_second": step / (time.perf_counter() - start),
            }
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
    online: nn.Module,
    target: nn.Module,
    optimiser: torch.optim.Optimizer,
    experience: Experience,
    rng: np.random.Generator,
    settings: TrainSettings,
) -> float:
    batch = experience.memory.sample(settings.batch_size, rng)
    both = np.concatenate([batch.observations, batch.next_observations])
    frames = torch.from_numpy(experience.draw(both))
    now, after = frames[: settings.batch_size], frames[settings.batch_size :]
    with torch.no_grad():
        value = soft_target(target(after), settings.tau)
        keep = torch.from_numpy(~batch.terminated).float()
        y = torch.from_numpy(batch.rewards) + settings.gamma * keep * value
    q = online(now).gather(1, torch.from_numpy(batch.actions)[:, None])[:, 0]
    loss = nn.functional.smooth_l1_loss(q, y)
    optimiser.zero_grad()
    loss.backward()
    nn.utils.clip_grad_norm_(online.parameters(), settings.max_grad_norm)
    optimiser.step()
    return loss.item()
