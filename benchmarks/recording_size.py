"""Size and cost of a run's recording: the default `lab run` (HOO, the paper's preset, the
shipped skills, 1,000 iterations), recorded with frames of every episode, recorded without
frames, and not recorded at all (before and after the others), in this one invocation.

    python benchmarks/recording_size.py [--iterations 1000] [--skills shipped] [--threads 1]

It prints each file's size (goals: <= 8 MB with frames, <= 0.5 MB without), the wall time of
each run, and the ratio of the recorded run's time to the unrecorded one's (goal <= 1.3x). The
runs make the same choices and returns (checked). The run without frames goes first: it also
fills the truth's cache of the expected returns of the weights chosen, which the others then
find (its time is not compared). Each run's time includes closing its recording (compaction
included).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import skills
from lab.loop.runs import Runs
from lab.loop.sources import load_source
from lab.loop.specs import RunSpec
from lab.loop.truth import Truth, cache_directory

GOAL_MB, GOAL_NO_FRAMES_MB, GOAL_RATIO = 8.0, 0.5, 1.3


def run(
    spec: RunSpec, source, truth: Truth, iterations: int, path: Path | None, frames: bool
) -> tuple[float, np.ndarray]:
    """Wall time of one run of `iterations` (its recording closed), and its returns."""
    start = time.perf_counter()
    runs = Runs(
        [spec],
        source,
        truth,
        record_to=lambda s: path,
        frames=lambda t: frames,
        config={"iterations": iterations},
    )
    for _ in range(iterations):
        runs.step_all()
    runs.close()
    return time.perf_counter() - start, np.array(runs.rewards[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--skills", default="shipped")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    spec = RunSpec("hoo", {}, 0, "paper")
    with skills.use_threads(args.threads), tempfile.TemporaryDirectory() as scratch:
        source = load_source(args.skills)
        truth = Truth(source, cache=cache_directory())
        truth.tabulate()
        framed, plain = Path(scratch) / "frames.rrd", Path(scratch) / "no-frames.rrd"
        # First, as it fills the truth's cache of the weights the run chooses (the same in each).
        plain_s, plain_r = run(spec, source, truth, args.iterations, plain, frames=False)
        before_s, none_r = run(spec, source, truth, args.iterations, None, frames=False)
        framed_s, framed_r = run(spec, source, truth, args.iterations, framed, frames=True)
        after_s, _ = run(spec, source, truth, args.iterations, None, frames=False)
        same = np.array_equal(none_r, framed_r) and np.array_equal(none_r, plain_r)
        framed_mb, plain_mb = framed.stat().st_size / 1e6, plain.stat().st_size / 1e6
    none_s = (before_s + after_s) / 2
    ratio = framed_s / none_s
    print(f"{args.iterations} iterations of {spec.name}, skills {args.skills}:")
    print(
        f"  not recorded            {none_s:7.1f} s  (the mean of {before_s:.1f} s before and "
        f"{after_s:.1f} s after the others)"
    )
    print(
        f"  frames of every episode {framed_s:7.1f} s  {framed_mb:6.2f} MB  (goal <= {GOAL_MB} MB: "
        f"{'met' if framed_mb <= GOAL_MB else 'MISSED'})"
    )
    print(
        f"  without frames (first)  {plain_s:7.1f} s  {plain_mb:6.2f} MB  (goal <= "
        f"{GOAL_NO_FRAMES_MB} MB: {'met' if plain_mb <= GOAL_NO_FRAMES_MB else 'MISSED'})"
    )
    print(
        f"  recorded with frames / not recorded: {ratio:.2f}x (goal <= {GOAL_RATIO}x: "
        f"{'met' if ratio <= GOAL_RATIO else 'MISSED'}); the same returns: {same}"
    )


if __name__ == "__main__":
    main()
