"""Training and inference speed of the skills on this machine.

    python benchmarks/train_speed.py [--task purple_circle] [--steps N] [--threads 1]
                                     [--skip-training]

1. The cost of one update (batch 128: the target network on the next states, the online one on
   the states, backward, Adam) reading frames through the tiles (`CellQNetwork.from_tiles`, as
   training does) against reading the drawn frames (`forward`, as training did before), in the
   same process, on the same batches.
2. Trains one skill exactly as the shipped ones were (`lab train --task TASK`, default
   settings), reports env steps, updates and wall time, and scores it against the oracle on
   2,000 layouts it never saw: goal <= 300 s on one thread with success >= 99%, return >= 97% of
   optimal and no greedy loop (an episode that reaches the step limit). The load average before
   and after says how idle the machine was.
3. Greedy inference at batch 256 of the skill network against a Nature-DQN CNN (the usual
   Atari network, 84 x 84 input) in the same run: goal >= 20,000 frames/s.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np
import torch
from torch import nn

import skills
from lab.commands import train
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="purple_circle")
    parser.add_argument("--steps", type=int, default=skills.TrainSettings.steps)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--skip-training", action="store_true", help="inference only")
    args = parser.parse_args()
    with skills.use_threads(args.threads):
        frames, tiled = update_milliseconds(tiled=False), update_milliseconds(tiled=True)
    print(
        f"one update, batch 128, {args.threads} thread(s): through the frames {frames:.1f} ms, "
        f"through the tiles {tiled:.1f} ms ({frames / tiled:.2f}x)"
    )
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
