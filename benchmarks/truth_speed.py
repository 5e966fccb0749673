"""Speed of the truth's greedy play (`lab.loop.greedy`) against the straightforward one: the
public `lab.oracle.greedy_returns` asking a callable that gathers the value maps
(`ValueMaps.at`) and composes them by the public rule (`skills.compose`) at every step, the
way the truth played before (with today's `ValueMaps`, which find the cells to compute without
the sort that took 4 s of the old cold start-up: that is not in this baseline).

    python benchmarks/truth_speed.py [--skills shipped] [--layouts 15000] [--weights 200]
                                     [--at-once 50] [--rule eq9] [--every-cell]

Both in this process, on the same layouts, each on a truth of its own:

1. new weights, as HOO and Zooming choose them in a sweep: `--weights` uniform random weights,
   `--at-once` of them per `Truth.prepare`, on truths whose value maps are read from one warm
   cache (each computes the cells its weights visit first itself); prints the time per new
   weight of both, their ratio, and whether the means are the same bit for bit;
2. the cold start-up's tabulation (every weight of the grid on every layout, the value maps
   computed on an empty cache, as `lab run` begins): both times, their ratio, and whether
   the grid's means and each layout's outcomes are the same bit for bit.

With `--every-cell`, also the cold truth with the learned skills' Q computed only at the cells
the greedy policy visits against at every cell of every layout (the way it was before that).
The machine's load average is printed at the start and the end: other processes share the
cores, so the figures vary from run to run.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

import skills
from lab.env.game import N_OBJECTS
from lab.loop.preferences import Preference
from lab.loop.sources import SKILLS, DQNSkills, load_source
from lab.loop.truth import GAMES_AT_ONCE, Play, Truth, weight_key
from lab.oracle.exact import greedy_returns


def straightforward(truth: Truth, ws: np.ndarray) -> np.ndarray:
    """Each layout's outcomes [K, layouts, 7] at weights `ws` [K, n_skills], played by the
    public `greedy_returns` on the public rule's composition, in the truth's parts."""
    rule = skills.composition(truth.play.rule)
    out = np.zeros((len(ws), len(truth.layouts), N_OBJECTS + 1))
    size = max(1, GAMES_AT_ONCE // len(ws))
    for first in range(0, len(truth.layouts), size):
        layouts = truth.layouts[first : first + size]
        m = len(layouts)

        def composed(games, cells, first=first, m=m):
            k, layout = np.divmod(games, m)
            return rule(truth.value_maps.at(first + layout, cells), ws[k].T, truth.tau)

        games = np.tile(layouts, (len(ws), 1))
        _, steps, got = greedy_returns(composed, games, np.zeros(N_OBJECTS), truth.max_steps)
        part = np.zeros((len(games), N_OBJECTS + 1))
        picked = got >= 0
        part[np.flatnonzero(picked), got[picked]] = 1.0
        part[:, N_OBJECTS] = steps
        out[:, first : first + len(layouts)] = part.reshape(len(ws), len(layouts), -1)
    return out


def timed(work) -> tuple[float, object]:
    start = time.perf_counter()
    result = work()
    return time.perf_counter() - start, result


def new_weights(args: argparse.Namespace, source, play: Play, scratch: Path) -> None:
    warm = Truth(source, args.layouts, play=play, cache=scratch)
    warm.tabulate()  # the grid's cells computed and kept: what a sweep starts from
    rng = np.random.default_rng(1)
    ws = np.array([weight_key(w) for w in rng.dirichlet(np.ones(warm.n_skills), args.weights)])
    batches = [ws[i : i + args.at_once] for i in range(0, len(ws), args.at_once)]
    before_truth = Truth(source, args.layouts, play=play, cache=scratch)
    before_s, before = timed(
        lambda: np.concatenate([straightforward(before_truth, b).mean(axis=1) for b in batches])
    )
    after_truth = Truth(source, args.layouts, play=play, cache=scratch)
    after_s, _ = timed(lambda: [after_truth.prepare(b) for b in batches])
    after = np.array([np.append(*after_truth.outcomes(w)) for w in ws])
    print(
        f"new weights ({args.weights}, {args.at_once} a prepare, on {args.layouts} layouts): "
        f"straightforward {before_s / len(ws) * 1e3:.1f} ms a weight, the truth's "
        f"{after_s / len(ws) * 1e3:.1f} ms: {before_s / after_s:.1f}x faster; the same means "
        f"bit for bit: {np.array_equal(before, after)}"
    )


def cold_start(args: argparse.Namespace, source, play: Play) -> None:
    with tempfile.TemporaryDirectory() as empty:
        after_s, after = timed(lambda: Truth(source, args.layouts, play=play, cache=Path(empty)))
        tabulate_s, _ = timed(after.tabulate)
    before_s, before = timed(lambda: Truth(source, args.layouts, play=play))
    play_s, outcomes = timed(lambda: straightforward(before, before.weights))
    before_s += play_s
    means = np.array([np.append(*after.outcomes(w)) for w in after.weights])
    same = np.array_equal(outcomes.mean(axis=1), means) and all(
        np.array_equal(outcomes[k], after.per_layout(w)) for k, w in enumerate(after.weights)
    )
    print(
        f"cold start-up ({len(after.weights)} weights x {args.layouts} layouts, the value maps "
        f"computed): straightforward {before_s:.1f} s, the truth's {after_s + tabulate_s:.1f} s "
        f"(kept in its cache too): {before_s / (after_s + tabulate_s):.1f}x faster; the same "
        f"outcomes bit for bit: {same}"
    )


def every_cell(args: argparse.Namespace) -> None:
    truths, times = [], []
    for source in (DQNSkills(SKILLS, per_cell=False), load_source("shipped")):
        seconds, truth = timed(lambda source=source: Truth(source, args.layouts))
        times.append(seconds + timed(truth.tabulate)[0])
        truths.append(truth)
    every, visited = truths
    paper = Preference("paper", 0)
    preference = (paper.values(), paper.step_cost)
    same = np.array_equal(every.curve(*preference), visited.curve(*preference)) and np.array_equal(
        every.standard_errors(*preference), visited.standard_errors(*preference)
    )
    print(
        f"{args.layouts} layouts, shipped skills, cold: every cell {times[0]:.1f} s, the visited "
        f"cells only ({visited.value_maps.known.mean():.1%} of them) {times[1]:.1f} s: "
        f"{times[0] / times[1]:.1f}x faster; the same truth bit for bit: {same}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skills", default="shipped")
    parser.add_argument("--layouts", type=int, default=15000)
    parser.add_argument("--weights", type=int, default=200)
    parser.add_argument("--at-once", type=int, default=50)
    parser.add_argument("--rule", default="eq9", choices=tuple(skills.RULES))
    parser.add_argument("--every-cell", action="store_true")
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f}; skills {args.skills}, {args.rule}")
    source, play = load_source(args.skills), Play(rule=args.rule)
    with tempfile.TemporaryDirectory() as scratch:
        new_weights(args, source, play, Path(scratch))
    cold_start(args, source, play)
    if args.every_cell:
        every_cell(args)
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
