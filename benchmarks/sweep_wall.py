"""Wall time of whole sweeps, as a user runs them: `lab sweep` from launch to its results table.

    python benchmarks/sweep_wall.py [--sweeps table1 contextual10k] [--workers 1 2]

- table1: the full Table 1 sweep, `lab sweep` (200 runs x 1,000 iterations, the shipped skills;
  goal <= 75 s on the 2-core machine, idle);
- contextual10k: REPRODUCTION.md's 10,000-iteration contextual sweep, `lab sweep --algorithms
  linucb lints --settings 2 --iterations 10000 --skills oracle --checkpoint-every 1000
  --frames-every 1000` (20 runs; goal <= 5 min).

Each sweep runs once per `--workers` value, into a temporary directory, after a one-iteration
run of the same sweep that leaves the oracle's truth in the user's cache (as any earlier sweep
would), so the times compare the sweeps themselves. The load average is printed before and
after each, since other work on the machine slows them.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from lab.commands.settings import usable_cores

SWEEPS = {
    "table1": ([], 75.0),
    "contextual10k": (
        [
            "--algorithms", "linucb", "lints", "--settings", "2", "--iterations", "10000",
            "--skills", "oracle", "--checkpoint-every", "1000", "--frames-every", "1000",
        ],
        300.0,
    ),
}  # fmt: skip


def load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def sweep(args: list[str], out: Path) -> float:
    """Seconds from launch to exit of `lab sweep ARGS --out OUT`; raises if it fails."""
    command = [sys.executable, "-m", "lab", "sweep", *args, "--out", str(out), "--no-progress"]
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweeps", nargs="+", choices=tuple(SWEEPS), default=tuple(SWEEPS))
    parser.add_argument("--workers", nargs="+", type=int, default=[1, usable_cores()])
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        for name in args.sweeps:
            extra, goal = SWEEPS[name]
            sweep([*extra, "--iterations", "1"], Path(scratch) / f"{name}-warm")  # the last wins
            for workers in args.workers:
                before = load()
                seconds = sweep(
                    [*extra, "--workers", str(workers)], Path(scratch) / f"{name}-{workers}"
                )
                verdict = "met" if seconds <= goal else "MISSED"
                print(
                    f"{name}, {workers} worker(s): {seconds:.1f} s (goal <= {goal:.0f} s: "
                    f"{verdict}); load before {before}, after {load()}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
