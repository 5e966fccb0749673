"""Speed of `lab sweep`: a 1/20 slice of the paper's sweep, batched, against the sequential loop.

    python benchmarks/sweep_speed.py [--iterations 50] [--skills shipped] [--threads 1]

The slice is every run of the full sweep (8 bandits x 5 settings x 5 seeds = 200 runs) for 50
of its 1000 iterations: 10,000 episodes from pixels, recordings on (frames every 100th episode),
regret against the oracle. It runs twice in this invocation:

1. batched, as `lab sweep` runs it (`lab.loop.runs.Runs`: one batched env step and one
   forward pass per skill for all 200 runs);
2. the straightforward sequential loop (`lab.loop.reference.play_run`): one run after
   another, one gymnasium env, one episode at a time, one forward pass per skill per step at
   batch 1, the same bandits, truth and recordings.

It prints both wall times, the ratio (goal >= 20x), the full sweep's time extrapolated from the
batched slice (goal <= 15 minutes), and whether both loops gave every run the same returns.
The oracle's truth (value maps of 1,000 layouts), shared by both, is computed before timing.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import skills
from lab.loop.paper import PAPER_SEEDS, TABLE_1, table_1_specs
from lab.loop.reference import play_run
from lab.loop.runs import Runs
from lab.loop.sources import SKILLS, SkillSource, load_source
from lab.loop.specs import RunSpec
from lab.loop.truth import Truth
from lab.record.writer import RunRecording

FRAMES_EVERY = 100


def batched(specs: list[RunSpec], source: SkillSource, truth: Truth, iterations: int, out: Path):
    runs = Runs(
        specs,
        source,
        truth,
        record_to=lambda spec: out / f"{spec.name}.rrd",
        frames=lambda t: t % FRAMES_EVERY == 0,
        config={"iterations": iterations},
        batched=True,
    )
    for _ in range(iterations):
        runs.step_all()
    runs.close()
    return [np.array(r) for r in runs.rewards]


def sequential(
    specs: list[RunSpec], source: SkillSource, truth: Truth, iterations: int, out: Path
) -> list[np.ndarray]:
    """Algorithm 1 one run, one episode, one step and one forward pass at a time."""
    rewards = []
    for spec in specs:
        config = {"name": spec.name, "skills": list(SKILLS), "preset": spec.preset}
        recording = RunRecording(
            out / f"{spec.name}.rrd", {**config, "bandit": spec.bandit}, batched=True
        )
        frames = lambda t: t % FRAMES_EVERY == 0  # noqa: E731
        returns, _ = play_run(spec, source, truth, iterations, recording=recording, frames=frames)
        recording.close()
        rewards.append(np.array(returns))
    return rewards


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=50)
    parser.add_argument("--skills", default="shipped")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    specs = table_1_specs(tuple(TABLE_1), 5, PAPER_SEEDS)
    with skills.use_threads(args.threads), tempfile.TemporaryDirectory() as scratch:
        source = load_source(args.skills)
        truth = Truth(source)
        truth.curve(np.zeros(6), 0.1)  # tabulates mu on GRID once, for both loops
        start = time.perf_counter()
        fast = batched(specs, source, truth, args.iterations, Path(scratch) / "batched")
        batched_s = time.perf_counter() - start
        start = time.perf_counter()
        slow = sequential(specs, source, truth, args.iterations, Path(scratch) / "sequential")
        sequential_s = time.perf_counter() - start
    episodes = len(specs) * args.iterations
    same = sum(np.array_equal(a, b) for a, b in zip(fast, slow, strict=True))
    full = batched_s * 1000 / args.iterations / 60
    ratio = sequential_s / batched_s
    print(
        f"slice: {len(specs)} runs x {args.iterations} iterations = {episodes:,} episodes, "
        f"skills {args.skills}, {args.threads} thread(s)\n"
        f"batched (lab sweep): {batched_s:.1f} s ({episodes / batched_s:,.0f} episodes/s)\n"
        f"sequential loop:     {sequential_s:.1f} s ({episodes / sequential_s:,.0f} episodes/s)\n"
        f"ratio {ratio:.1f}x (goal >= 20x: {'met' if ratio >= 20 else 'MISSED'}); "
        f"full sweep extrapolated {full:.1f} min (goal <= 15: {'met' if full <= 15 else 'MISSED'})"
        f"\nsame returns in both loops: {same} of {len(specs)} runs"
    )


if __name__ == "__main__":
    main()
