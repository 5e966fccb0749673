"""The truth's cold start-up with learned skills: their Q computed only at the cells the greedy
policy visits (`lab.loop.truth.ValueMaps`) against every cell of every layout, the way the
truth computed them before.

    python benchmarks/truth_speed.py [--layouts 3000]

Both in this process, on the same layouts, without a cache; prints both times, the ratio, the
share of cells computed, and whether the two truths' mu(w) and standard errors under the paper
preset agree bit for bit.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from lab.loop.preferences import Preference
from lab.loop.sources import SKILLS, DQNSkills, load_source
from lab.loop.truth import Truth


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--layouts", type=int, default=3000)
    args = parser.parse_args()
    shipped = load_source("shipped")
    truths, times = [], []
    for source in (DQNSkills(SKILLS, per_cell=False), shipped):
        start = time.perf_counter()
        truth = Truth(source, args.layouts)
        truth.tabulate()
        times.append(time.perf_counter() - start)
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


if __name__ == "__main__":
    main()
