"""How soon `lab gui` serves its page after launch, on an empty truth cache and on a warm one.

    python benchmarks/gui_startup.py [--skills shipped] [--truth-layouts 15000] [--repeats 3]

Launches `lab gui` (a fresh process, on a free loopback port, with a fresh truth cache in a
temporary XDG_CACHE_HOME), reads the URL it prints and asks for it (with its token) until the
page answers 200: the time from launch to that answer is the start-up. Then it waits for the
oracle's truth (the process says so in the page only; here: until the cache holds the truth's
tables) and launches again on the warm cache. Goal: the page served within 3 s of launch, cold
or warm (the truth is computed in the background, its progress in the page). As a baseline in
the same invocation: the time to start a Python that imports torch and viser and does nothing.

The machine's load average is printed at the start and the end: other processes share the
cores, so the figures vary from run to run.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

GOAL_S = 3.0


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def served_after(argv: list[str], env: dict[str, str]) -> tuple[float, subprocess.Popen]:
    """Seconds from launching `argv` (a `lab gui`) to its page's first 200, and the process."""
    start = time.monotonic()
    process = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env
    )
    for line in process.stdout:
        if line.startswith("lab gui: http://"):
            url = line.split()[2]
            break
    else:
        raise RuntimeError(f"lab gui printed no URL (exit {process.wait()})")
    while True:
        try:
            with urllib.request.urlopen(url, timeout=5) as answer:
                if answer.status == 200:
                    return time.monotonic() - start, process
        except OSError:
            time.sleep(0.02)


def stop(process: subprocess.Popen) -> None:
    process.terminate()
    process.communicate(timeout=60)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skills", default="shipped")
    parser.add_argument("--truth-layouts", type=int, default=15000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    baseline = []
    for _ in range(args.repeats):
        start = time.monotonic()
        subprocess.run([sys.executable, "-c", "import torch, viser"], check=True)
        baseline.append(time.monotonic() - start)
    print(f"baseline, a Python importing torch and viser: {min(baseline):.2f} s (best)")
    with tempfile.TemporaryDirectory() as scratch:
        env = {**os.environ, "XDG_CACHE_HOME": scratch}
        argv = [sys.executable, "-m", "lab", "gui", "--skills", args.skills]
        argv += ["--truth-layouts", str(args.truth_layouts)]
        cold, process = served_after([*argv, "--port", str(free_port())], env)
        print(f"cold cache: page served {cold:.2f} s after launch (goal {GOAL_S:g} s)")
        truth = Path(scratch) / "composition-lab" / "truth"
        waited = time.monotonic()
        while not list(truth.glob("*/grid-*-means.npy")):  # the truth's tables, kept
            if process.poll() is not None:
                raise RuntimeError("lab gui ended before its truth was ready")
            time.sleep(0.2)
        print(f"  its truth was ready {cold + time.monotonic() - waited:.1f} s after launch")
        stop(process)
        warm = []
        for _ in range(args.repeats):
            took, process = served_after([*argv, "--port", str(free_port())], env)
            warm.append(took)
            stop(process)
        shown = ", ".join(f"{t:.2f}" for t in warm)
        print(f"warm cache: page served {shown} s after launch (goal {GOAL_S:g} s)")
    worst = max(cold, *warm)
    verdict = "met" if worst <= GOAL_S else "MISSED"
    print(f"worst {worst:.2f} s, {worst / min(baseline):.1f}x the baseline: goal {verdict}")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
