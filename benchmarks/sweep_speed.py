"""Speed of `lab sweep` on a slice of the paper's sweep: on every core, against its roofline, and
the batched loop against the sequential one.

    python benchmarks/sweep_speed.py [--iterations 100] [--skills shipped] [--workers K]
                                     [--threads 1] [--sequential-iterations 20]

The slice is every run of the full sweep (8 bandits x 5 settings x 5 seeds = 200 runs) for
`--iterations` of its 1000: episodes from pixels, recordings on (frames every 100th episode),
regret against the oracle's truth (opened from the cache first, as `lab sweep` does). In this
one invocation:

1. batched in this process (`lab.loop.runs.Runs`: one batched env step and one forward pass per
   skill over the distinct frames of each step, for all 200 runs), counting those frames and
   the batches they came in;
2. the sweep as `lab sweep` runs it: the runs split over K worker processes
   (`lab.loop.processes`, K = `--workers`, default every core), timed from the start of the
   executor (the workers' start-up included) to its results;
3. the roofline: the skills' greedy inference of batches of exactly those sizes, and nothing
   else, split over the same K processes running at once. No sweep that must evaluate those
   frames on these cores can be faster; the sweep's share is its time over this limit (goal:
   within 1.5x);
4. the straightforward sequential loop (`lab.loop.reference.play_run`: one run after another,
   one gymnasium env, one episode at a time, one forward pass per skill per step at batch 1,
   the same bandits, truth and recordings) over the first `--sequential-iterations`, against
   the same iterations of 1 (goal >= 20x).

It checks that all loops gave every run the same returns. A slice's times are mostly fixed
costs (the workers' start-up, opening, compacting and closing 200 recordings): whole sweeps are
timed by `benchmarks/sweep_wall.py`.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import tempfile
import time
from multiprocessing.synchronize import Event
from pathlib import Path

import numpy as np

import skills
from lab.commands.settings import usable_cores
from lab.commands.sweep import SweepSettings
from lab.env.vector import CollectVectorEnv
from lab.loop.executors import execute
from lab.loop.paper import PAPER_SEEDS, TABLE_1, table_1_specs
from lab.loop.reference import play_run
from lab.loop.runs import Runs
from lab.loop.sources import SKILLS, SkillSource, load_source
from lab.loop.specs import RunSpec
from lab.loop.sweep import groups
from lab.loop.truth import Truth
from lab.record.writer import RunRecording

FRAMES_EVERY = 100


class CountedSource:
    """A skill source that notes the size of every batch of frames its skills evaluate."""

    def __init__(self, source: SkillSource) -> None:
        self.source = source
        self.batches: list[int] = []

    def q(self, frames: np.ndarray, layouts: np.ndarray) -> np.ndarray:
        self.batches.append(len(frames))
        return self.source.q(frames, layouts)

    def __getattr__(self, name: str):
        return getattr(self.source, name)


def batched(
    specs: list[RunSpec], source: SkillSource, truth: Truth, iterations: int, out: Path
) -> tuple[list[np.ndarray], list[float], float]:
    """Every run's returns, the time after each iteration, and the whole time (the recordings
    opened and closed too, as a sweep's group does)."""
    opened = time.perf_counter()
    runs = Runs(
        specs,
        source,
        truth,
        record_to=lambda spec: out / f"{spec.name}.rrd",
        frames=lambda t: t % FRAMES_EVERY == 0,
        config={"iterations": iterations},
        batched=True,
    )
    start, after = time.perf_counter(), []
    for _ in range(iterations):
        runs.step_all()
        after.append(time.perf_counter() - start)
    runs.close()
    return [np.array(r) for r in runs.rewards], after, time.perf_counter() - opened


def on_every_core(settings: SweepSettings, specs: list[RunSpec]) -> tuple[list[np.ndarray], float]:
    """The slice as `lab sweep` runs it: every run's returns, and the executor's wall time."""
    jobs = groups(specs, "local", Path(settings.out), settings, {}, settings.workers)
    start = time.perf_counter()
    results = {r.name: r for r in execute(jobs, "local", progress=False)}
    seconds = time.perf_counter() - start
    return [results[spec.name].mean_reward for spec in specs], seconds


def infer(skill_names: str, batches: list[int], threads: int, go: Event, told) -> None:
    """A roofline worker: its share of the batches through the skills, timed from `go`."""
    with skills.use_threads(threads):
        source = load_source(skill_names)
        env = CollectVectorEnv(max(batches), copy=False)
        frames, _ = env.reset(seed=0)
        frames, layouts = frames.copy(), env.state  # writable, as the sweep's frames are
        source.q(frames, layouts)  # warm
        told.put("ready")
        go.wait()
        start = time.perf_counter()
        for size in batches:
            source.q(frames[:size], layouts[:size])
        told.put(time.perf_counter() - start)


def roofline(skill_names: str, batches: list[int], workers: int, threads: int) -> float:
    """The wall time of the batches' inference alone, dealt out over `workers` processes that
    start together."""
    context = multiprocessing.get_context("spawn")
    go, told = context.Event(), context.Queue()
    ordered = sorted(batches, reverse=True)
    procs = [
        context.Process(target=infer, args=(skill_names, ordered[k::workers], threads, go, told))
        for k in range(workers)
    ]
    for p in procs:
        p.start()
    assert all(told.get() == "ready" for _ in procs)
    go.set()
    seconds = max(told.get() for _ in procs)
    for p in procs:
        p.join()
    return seconds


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
    parser.add_argument("--iterations", type=int, default=100)
    parser.add_argument("--skills", default="shipped")
    parser.add_argument("--workers", type=int, default=usable_cores())
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--sequential-iterations", type=int, default=20)
    args = parser.parse_args()
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    specs = table_1_specs(tuple(TABLE_1), 5, PAPER_SEEDS)
    with tempfile.TemporaryDirectory() as scratch:
        settings = SweepSettings(
            skills=args.skills,
            iterations=args.iterations,
            frames_every=FRAMES_EVERY,
            checkpoint_every=args.iterations,
            workers=args.workers,
            threads=args.threads,
            progress=False,
            out=str(Path(scratch) / "sweep"),
        )
        with skills.use_threads(args.threads):
            source = CountedSource(settings.open_source())
            truth = settings.open_truth(source.source, lambda line: None)
            one_out = Path(scratch) / "one"
            one, after, one_s = batched(specs, source, truth, args.iterations, one_out)
        every, every_s = on_every_core(settings, specs)
        limit = roofline(args.skills, source.batches, args.workers, args.threads)
        few = args.sequential_iterations
        with skills.use_threads(args.threads):
            start = time.perf_counter()
            slow = sequential(specs, source.source, truth, few, Path(scratch) / "sequential")
            sequential_s = time.perf_counter() - start
    frames = sum(source.batches)
    share = every_s / limit
    ratio = sequential_s / after[few - 1]
    same_every = sum(float(np.mean(r)) == m for r, m in zip(one, every, strict=True))
    same_slow = sum(np.array_equal(a[:few], b) for a, b in zip(one, slow, strict=True))
    episodes = len(specs) * args.iterations
    print(
        f"slice: {len(specs)} runs x {args.iterations} iterations = {episodes:,} episodes, skills "
        f"{args.skills}, {args.threads} torch thread(s) a process, {args.workers} worker(s)\n"
        f"batched, one process:     {one_s:.1f} s ({after[-1]:.1f} s of iterations, the rest "
        f"opening and closing the recordings); its skills evaluated {frames:,} frames in "
        f"{len(source.batches):,} batches (mean {frames / len(source.batches):.0f})\n"
        f"lab sweep, {args.workers} worker(s):   {every_s:.1f} s (start-up included), "
        f"{one_s / every_s:.2f}x one process\n"
        f"roofline, {args.workers} process(es):  {limit:.2f} s: the inference of those batches "
        f"alone\nshare: lab sweep takes {share:.2f}x its roofline (goal <= 1.5x: "
        f"{'met' if share <= 1.5 else 'MISSED'})\n"
        f"sequential loop, {few} iterations: {sequential_s:.1f} s against {after[few - 1]:.1f} s "
        f"batched: {ratio:.1f}x (goal >= 20x: {'met' if ratio >= 20 else 'MISSED'})\n"
        f"same returns: lab sweep {same_every} of {len(specs)} runs, sequential {same_slow} of "
        f"{len(specs)}\nload average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}"
    )


if __name__ == "__main__":
    main()
