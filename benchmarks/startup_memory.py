"""Peak memory and time of `lab run`'s start-up (the truth over 15,000 layouts) against a floor.

    python benchmarks/startup_memory.py [--skills shipped] [--truth-layouts 15000]

Runs, each in a fresh process, (1) the floor: importing the lab and its skills and one batched
forward pass of a skill (what any run needs), and (2) `lab run --iterations 1` with the
shipped skills and a recording, twice on a fresh, empty truth cache: cold (the value maps
computed and kept) and warm (read back). Prints each one's peak (RSS) and wall time, the
start-up's cost above the floor and warm against cold. Goal: the run's peak <= 500 MB.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

FLOOR = (
    "import numpy as np, skills, lab.loop.runs\n"
    "from lab.cli import fixed_mmap_threshold; fixed_mmap_threshold()  # as lab does\n"
    "skill = skills.load('purple_circle')\n"
    "skill.q(np.zeros((256, 84, 84, 3), np.uint8))\n"
)


MEASURE = (
    "import resource, subprocess, sys, time\n"
    "start = time.monotonic()\n"
    "subprocess.run(sys.argv[1:], check=True, capture_output=True)\n"
    "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, time.monotonic() - start)\n"
)


def peak_mb(argv: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """The peak resident memory of a process running `argv`, in MB (measured by a process of
    its own: RUSAGE_CHILDREN keeps the largest child's peak), and its wall time in seconds."""
    command = [sys.executable, "-c", MEASURE, *argv]
    out = subprocess.run(command, check=True, capture_output=True, env=env, text=True)
    kilobytes, seconds = out.stdout.split()
    return int(kilobytes) / 1024, float(seconds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skills", default="shipped")
    parser.add_argument("--truth-layouts", type=int, default=15_000)
    args = parser.parse_args()
    floor, _ = peak_mb([sys.executable, "-c", FLOOR])
    print(f"floor (imports, skills, one batch of 256 frames): {floor:.0f} MB")
    with tempfile.TemporaryDirectory() as scratch:
        env = {**os.environ, "XDG_CACHE_HOME": str(Path(scratch) / "cache")}
        run = [sys.executable, "-m", "lab", "run", "--iterations", "1", "--skills", args.skills]
        run += ["--truth-layouts", str(args.truth_layouts), "--no-progress", "--force"]
        run += ["--out", str(Path(scratch) / "run.rrd")]
        peaks, times = [], []
        for start in ("cold", "warm"):
            peak, seconds = peak_mb(run, env)
            peaks.append(peak)
            times.append(seconds)
            print(
                f"lab run --iterations 1 --skills {args.skills} --truth-layouts "
                f"{args.truth_layouts}, {start} cache: {peak:.0f} MB peak ({peak - floor:.0f} MB "
                f"above the floor, {peak / floor:.2f}x), {seconds:.1f} s"
            )
    print(f"warm start-up against cold: {times[0] / times[1]:.1f}x faster")
    print(f"goal <= 500 MB: {'met' if max(peaks) <= 500 else 'MISSED'}")


if __name__ == "__main__":
    main()
