"""Training and inference speed of the skills on this machine.

    python benchmarks/train_speed.py [--task purple_circle] [--steps N] [--threads 1]
                                     [--profile-steps 60000] [--skip-training]

1. The cost of one update (batch 128: the target network on the next states, the online one on
   the states, backward, Adam) reading frames through the tiles (`CellQNetwork.from_tiles`, as
   training does) against reading the drawn frames (`forward`, as training did before), in the
   same process, on the same batches.
2. The profile of a 20,000-step training run (the labelled phases of `skills.train` under
   `torch.profiler`): milliseconds per step and per update in each phase, the operators that
   take the time, and the floor this puts under the full recipe's steps and updates. Then
   `--profile-steps` of training with and without flushing denormal floats: the ratio, and
   whether the weights are the same.
3. Trains one skill exactly as the shipped ones were (`lab train --task TASK`, default
   settings), reports env steps, updates and wall time, and scores it against the oracle on
   2,000 layouts it never saw: goal <= 300 s on one thread with success >= 99%, return >= 97% of
   optimal and no greedy loop (an episode that reaches the step limit). The load average before
   and after says how idle the machine was.
4. Greedy inference at batch 256 of the skill network against a Nature-DQN CNN (the usual
   Atari network, 84 x 84 input) in the same run: goal >= 20,000 frames/s.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import torch
from torch import nn

import skills
from lab.commands import train
from lab.commands.train import ENV_ID
from lab.env.game import draw_layouts, random_layouts
from lab.env.vector import CollectVectorEnv
from skills.train import soft_target


class NatureCNN(nn.Module):
    """The DQN network of Mnih et al. (2015), as a baseline for speed only."""

    def __init__(self) -> None:
        super().__init__()
        self.layers = nn.Sequential(
            nn.Conv2d(3, 32, 8, stride=4),
            nn.ReLU(),
            nn.Conv2d(32, 64, 4, stride=2),
            nn.ReLU(),
            nn.Conv2d(64, 64, 3, stride=1),
            nn.ReLU(),
            nn.Flatten(),
            nn.Linear(64 * 7 * 7, 512),
            nn.ReLU(),
            nn.Linear(512, 5),
        )

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        return self.layers(frames.permute(0, 3, 1, 2).float() / 255.0 - 0.5)


def frames_per_second(network: nn.Module, frames: torch.Tensor, seconds: float = 3.0) -> float:
    with torch.inference_mode():
        network(frames)
        count, start = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - start) < seconds:
            network(frames).argmax(dim=1)
            count += len(frames)
    return count / elapsed


def update_milliseconds(tiled: bool, rounds: int = 150) -> float:
    """The mean wall time of one soft-DQN update at batch 128, through the tiles or the frames."""
    rng = np.random.default_rng(0)
    layouts = random_layouts(rng, 4096)
    online, target = skills.CellQNetwork(), skills.CellQNetwork()
    optimiser = torch.optim.Adam(online.parameters(), lr=1e-3, fused=True)
    tiles = torch.from_numpy(CollectVectorEnv.tiles)

    def q(network: skills.CellQNetwork, states: np.ndarray) -> torch.Tensor:
        if tiled:
            return network.from_tiles(torch.from_numpy(CollectVectorEnv.tile_map(states)), tiles)
        return network(torch.from_numpy(draw_layouts(states)))

    def update() -> None:
        batch = layouts[rng.integers(0, len(layouts), 256)]
        with torch.no_grad():
            y = soft_target(q(target, batch[128:]), 0.05)
        loss = nn.functional.smooth_l1_loss(q(online, batch[:128])[:, 0], y)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()

    for _ in range(10):
        update()
    start = time.perf_counter()
    for _ in range(rounds):
        update()
    return (time.perf_counter() - start) / rounds * 1e3


PROFILE_STEPS = 20_000
"""Env steps under the profiler (whose summary takes about 2.5x as long as the run)."""
PHASES = (
    "act",
    "step games",
    "update: sample",
    "update: target network",
    "update: online network",
    "update: backward",
    "update: clip and Adam",
)
"""The labels `skills.train` gives the phases of a step and of an update."""


def make_env_of(task: str) -> Callable[[int], gym.vector.VectorEnv]:
    """The batched game of `task` as `lab train` makes it."""
    limit = train.TrainSettings.episode_steps
    return lambda n: gym.make_vec(ENV_ID, num_envs=n, task=task, max_steps=limit)


def profile(task: str, steps: int, threads: int) -> tuple[dict, list]:
    """Train `task` for `steps` env steps under `torch.profiler`: the phases' (milliseconds per
    call, calls), and the operators taking the most time of their own (name, milliseconds)."""
    settings = skills.TrainSettings(steps=steps, threads=threads)
    with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as recorded:
        skills.train(make_env_of(task), settings, progress=False)
    events = recorded.key_averages()
    phases = {e.key: (e.cpu_time_total / e.count / 1e3, e.count) for e in events if e.key in PHASES}
    operators = sorted(
        (e for e in events if e.key.startswith("aten::")), key=lambda e: -e.self_cpu_time_total
    )
    return phases, [(e.key, e.self_cpu_time_total / 1e3) for e in operators[:6]]


def timed_training(
    task: str, steps: int, threads: int, flush_denormals: bool
) -> tuple[float, dict[str, torch.Tensor]]:
    """The wall time of training `task` for `steps` env steps, and the weights it learned."""
    settings = skills.TrainSettings(steps=steps, threads=threads)
    start = time.perf_counter()
    skill = skills.train(
        make_env_of(task), settings, progress=False, flush_denormals=flush_denormals
    )
    return time.perf_counter() - start, skill.network.state_dict()


def report_profile(task: str, steps: int, threads: int) -> None:
    """The profile of a 20,000-step run, the flush's gain over `steps` and the recipe's floor."""
    phases, operators = profile(task, PROFILE_STEPS, threads)
    updates = phases["update: sample"][1]
    update = sum(ms for name, (ms, _) in phases.items() if name.startswith("update"))
    step = phases["act"][0] + phases["step games"][0]
    print(f"profile of {PROFILE_STEPS:,} env steps ({updates:,} updates), {threads} thread(s):")
    for name in PHASES:
        ms, calls = phases[name]
        print(f"  {name:<24} {ms:6.2f} ms x {calls:,}")
    print(f"  one update {update:.1f} ms, one batched step (act and step the games) {step:.1f} ms")
    spent = sum(ms for _, ms in operators)
    print(
        "  operators with the most time of their own, ms per update: "
        + ", ".join(f"{name} {ms / updates:.2f}" for name, ms in operators)
        + f" ({spent / updates:.1f} of the {update:.1f} ms)"
    )
    recipe = skills.TrainSettings()
    learning = recipe.batched_steps - -(-recipe.learning_starts // recipe.envs) + 1
    full_updates = recipe.updates_per_step * learning
    floor = full_updates * update / 1e3 + recipe.batched_steps * step / 1e3
    print(
        f"  the shipped recipe: {full_updates:,.0f} updates and {recipe.batched_steps:,} batched "
        f"steps at these costs = {floor:.0f} s before its evaluation (goal 300 s)"
    )
    flushed, flushed_weights = timed_training(task, steps, threads, flush_denormals=True)
    kept, kept_weights = timed_training(task, steps, threads, flush_denormals=False)
    same = all(torch.equal(flushed_weights[k], kept_weights[k]) for k in kept_weights)
    print(
        f"training {steps:,} steps: {flushed:.1f} s flushing denormals, {kept:.1f} s keeping "
        f"them ({kept / flushed:.2f}x); the same weights: {'yes' if same else 'NO'}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="purple_circle")
    parser.add_argument("--steps", type=int, default=skills.TrainSettings.steps)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument(
        "--profile-steps",
        type=int,
        default=60_000,
        help="env steps of the runs with and without flushing denormals; 0: no profile",
    )
    parser.add_argument("--skip-training", action="store_true", help="no training, no profile")
    args = parser.parse_args()
    with skills.use_threads(args.threads):
        frames, tiled = update_milliseconds(tiled=False), update_milliseconds(tiled=True)
    print(
        f"one update, batch 128, {args.threads} thread(s): through the frames {frames:.1f} ms, "
        f"through the tiles {tiled:.1f} ms ({frames / tiled:.2f}x)"
    )
    if args.profile_steps and not args.skip_training:
        report_profile(args.task, args.profile_steps, args.threads)
    if not args.skip_training:
        load_before = os.getloadavg()[0]
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            train.main(
                train.TrainSettings(task=args.task, steps=args.steps, out=out, threads=args.threads)
            )
            wall = time.perf_counter() - start
            skill = skills.load(f"{out}/{args.task}")
        scores, record = skill.metadata["evaluation"], skill.metadata["training"]
        good = scores["success_rate"] >= 0.99 and scores["return_ratio"] >= 0.97
        quality = good and not scores["loops"]
        print(
            f"training: {record['env_steps']} env steps, {record['updates']} updates, "
            f"{wall:.0f} s wall with evaluation ({wall / 300:.2f} of the 300 s budget), load "
            f"average {load_before:.2f} before and {os.getloadavg()[0]:.2f} after; success "
            f"{scores['success_rate']:.2%}, return {scores['return_ratio']:.2%} of optimal, "
            f"{scores['loops']} loops in {scores['layouts']} layouts: quality "
            f"{'met' if quality else 'MISSED'}; time {'met' if wall <= 300 else 'MISSED'}"
        )
    frames = torch.from_numpy(draw_layouts(random_layouts(np.random.default_rng(0), 256)))
    with skills.use_threads(args.threads):
        ours = frames_per_second(skills.CellQNetwork().eval(), frames)
        nature = frames_per_second(NatureCNN().eval(), frames)
    print(
        f"greedy inference, batch 256, {args.threads} thread(s): "
        f"CellQNetwork {ours:,.0f} frames/s, Nature-DQN CNN {nature:,.0f} frames/s "
        f"({ours / nature:.1f}x); "
        f"goal >= 20,000: {'met' if ours >= 20_000 else 'MISSED'}"
    )


if __name__ == "__main__":
    main()
