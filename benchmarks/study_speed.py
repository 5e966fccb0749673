"""The time of `lab study`'s default grid (goal <= 60 s on this machine), on all cores and on one.

    python benchmarks/study_speed.py [--workers N] [--skip-one]

Runs `lab.loop.study.study_map` on the default grid (the oracle at every tau, the shipped DQN
skills at the taus the library holds), first with `--workers` processes (default: every core),
then with one, in the same invocation, and checks that both give the same map. The load average
before says how idle the machine was.
"""

from __future__ import annotations

import argparse
import os
import time

from lab.loop.study import StudyGrid, study_map


def timed(grid: StudyGrid, workers: int) -> tuple[float, list]:
    start = time.perf_counter()
    cells = study_map(grid, workers=workers)
    return time.perf_counter() - start, cells


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--skip-one", action="store_true", help="no run on one process")
    args = parser.parse_args()
    grid = StudyGrid()
    load = os.getloadavg()[0]
    seconds, cells = timed(grid, args.workers)
    print(
        f"lab study, default grid ({len(grid.pairs())} (skills, tau) pairs, {len(cells)} cells), "
        f"{args.workers} worker(s): {seconds:.1f} s, load average {load:.2f} before; "
        f"goal <= 60 s: {'met' if seconds <= 60 else 'MISSED'}"
    )
    if not args.skip_one:
        alone, same = timed(grid, 1)
        print(
            f"on one process: {alone:.1f} s ({alone / seconds:.2f}x); the same map: "
            f"{'yes' if same == cells else 'NO'}"
        )


if __name__ == "__main__":
    main()
