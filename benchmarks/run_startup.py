"""How soon `lab run` reaches its first iteration, on an empty truth cache and on a warm one.

    python benchmarks/run_startup.py [--skills shipped] [--truth-layouts 15000] [--repeats 3]

Runs `lab run --iterations 1 --progress` (a fresh process each time, with a fresh truth cache
in a temporary XDG_CACHE_HOME, a recording in a temporary directory) and times it from launch
to its progress bar's first line (tqdm prints it as the first iteration begins), and to its
exit (that iteration and the recording's closing too). First on the empty cache (the truth
computed and kept), then `--repeats` times on the warm one. Goal: <= 3 s to the first
iteration (warm: the truth read back from the cache, its every array checked against its
SHA-256). As a baseline in the same invocation: a Python that only imports torch and rerun.

The machine's load average is printed at the start and the end: other processes share the
cores, so the figures vary from run to run.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GOAL_S = 3.0


def timed(argv: list[str], env: dict[str, str]) -> float:
    """Seconds from launching `argv` to its exit (which must be 0)."""
    start = time.monotonic()
    subprocess.run(argv, check=True, capture_output=True, env=env)
    return time.monotonic() - start


def first_iteration(argv: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Seconds from launching `argv` (a `lab run --progress`) to its progress bar's first line,
    which tqdm prints as the loop begins its first iteration; and to its exit (which must be
    0)."""
    start = time.monotonic()
    process = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    seen = b""
    while b"%|" not in seen:
        byte = process.stderr.read(1)
        if not byte:
            raise RuntimeError(f"lab run showed no progress bar: {seen[-300:]!r}")
        seen += byte
    begun = time.monotonic() - start
    process.stderr.read()
    if process.wait() != 0:
        raise RuntimeError(f"lab run failed: {seen[-300:]!r}")
    return begun, time.monotonic() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skills", default="shipped")
    parser.add_argument("--truth-layouts", type=int, default=15000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    env = dict(os.environ)
    imports = [sys.executable, "-c", "import torch, rerun"]
    baseline = min(timed(imports, env) for _ in range(args.repeats))
    print(f"baseline, a Python importing torch and rerun: {baseline:.2f} s (best)")
    with tempfile.TemporaryDirectory() as scratch:
        env["XDG_CACHE_HOME"] = scratch
        out = Path(scratch) / "run.rrd"
        argv = [sys.executable, "-m", "lab", "run", "--skills", args.skills, "--iterations", "1"]
        argv += ["--truth-layouts", str(args.truth_layouts), "--out", str(out), "--force"]
        argv += ["--progress"]
        cold, whole = first_iteration(argv, env)
        print(f"cold cache: the first iteration began {cold:.2f} s after launch (the truth")
        print(f"  computed); the whole 1-iteration run took {whole:.2f} s")
        warm = [first_iteration(argv, env) for _ in range(args.repeats)]
        shown = ", ".join(f"{begun:.2f}" for begun, _ in warm)
        worst = max(begun for begun, _ in warm)
        verdict = "met" if worst <= GOAL_S else "MISSED"
        print(f"warm cache: the first iteration began {shown} s after launch (goal {GOAL_S:g} s:")
        print(f"  {verdict}); the whole runs took {', '.join(f'{w:.2f}' for _, w in warm)} s")
        print(f"  worst warm {worst:.2f} s, {worst / baseline:.1f}x the baseline")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
