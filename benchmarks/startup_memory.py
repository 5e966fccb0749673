"""Peak memory of `lab run`'s start-up (the truth over 1,000 layouts) against a floor.

    python benchmarks/startup_memory.py [--skills shipped]

Runs, each in a fresh process, (1) the floor: importing the lab and its skills and one batched
forward pass of a skill (what any run needs), and (2) `lab run --iterations 1` with the
shipped skills, the truth over 1,000 layouts and a recording; prints both peaks (RSS) and the
start-up's cost above the floor. Goal: the run's peak <= 500 MB.
"""

from __future__ import annotations

import argparse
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
    "import resource, subprocess, sys\n"
    "subprocess.run(sys.argv[1:], check=True, capture_output=True)\n"
    "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
)


def peak_mb(argv: list[str]) -> float:
    """The peak resident memory of a process running `argv`, in MB (measured by a process of
    its own: RUSAGE_CHILDREN keeps the largest child's peak)."""
    out = subprocess.run([sys.executable, "-c", MEASURE, *argv], check=True, capture_output=True)
    return int(out.stdout) / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skills", default="shipped")
    args = parser.parse_args()
    floor = peak_mb([sys.executable, "-c", FLOOR])
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch) / "run.rrd"
        run = [sys.executable, "-m", "lab", "run", "--iterations", "1", "--skills", args.skills]
        peak = peak_mb([*run, "--out", str(out), "--no-progress"])
    print(
        f"floor (imports, skills, one batch of 256 frames): {floor:.0f} MB\n"
        f"lab run --iterations 1 --skills {args.skills}: {peak:.0f} MB peak, "
        f"{peak - floor:.0f} MB above the floor, {peak / floor:.2f}x\n"
        f"goal <= 500 MB: {'met' if peak <= 500 else 'MISSED'}"
    )


if __name__ == "__main__":
    main()
