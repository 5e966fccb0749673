"""Training and inference speed of the skills on this machine.

    python benchmarks/train_speed.py [--task purple_circle] [--steps N] [--skip-training]

1. Trains one skill exactly as the shipped ones were (`lab train --task TASK`, default
   settings), reports env steps, updates and wall time, and scores it against the oracle:
   goal <= 10 minutes (600 s) to success >= 99% and return >= 97% of optimal.
2. Greedy inference at batch 256 of the skill network against a Nature-DQN CNN (the usual
   Atari network, 84 x 84 input) in the same run: goal >= 20,000 frames/s.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np
import torch
from torch import nn

import skills
from lab.commands import train
from lab.env.game import draw_layouts, random_layouts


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="purple_circle")
    parser.add_argument("--steps", type=int, default=skills.TrainSettings.steps)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--skip-training", action="store_true", help="inference only")
    args = parser.parse_args()
    if not args.skip_training:
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            train.main(
                train.TrainSettings(task=args.task, steps=args.steps, out=out, threads=args.threads)
            )
            wall = time.perf_counter() - start
            skill = skills.load(f"{out}/{args.task}")
        scores, record = skill.metadata["evaluation"], skill.metadata["training"]
        quality = scores["success_rate"] >= 0.99 and scores["return_ratio"] >= 0.97
        print(
            f"training: {record['env_steps']} env steps, {record['updates']} updates, "
            f"{wall:.0f} s wall with evaluation ({wall / 600:.2f} of the 600 s budget); "
            f"quality {'met' if quality else 'MISSED'}; time {'met' if wall <= 600 else 'MISSED'}"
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
