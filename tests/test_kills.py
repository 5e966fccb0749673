"""SIGKILL at random moments, 20 times each, to `lab run` and to one `lab sweep` resumed after
every kill: nothing a run had already written is lost, and the sweep still ends with the
results of one never stopped; a recording killed loses at most its last second.

The moments are drawn from a seeded generator, after the process says it started (so that the
kills fall in its work, not in Python's start-up) and spread over its iterations, checkpoints
and resumes (the resume's rewrite of every recording included).
"""

import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from lab.cli import main
from lab.loop.sweep import saved_runs
from lab.record.reader import read_chunks, read_run
from lab.record.writer import RunRecording

pytestmark = pytest.mark.slow

KILLS = 20
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


CONFIG = {"name": "k", "skills": ["purple_circle", "beige_square"], "preset": "paper",
          "bandit": "ucb", "params": {}, "seed": 0, "iterations": 10}  # fmt: skip


def test_a_kill_while_a_resume_rewrites_a_recording_leaves_the_old_one_whole(tmp_path):
    """The moment a random kill seldom hits, hit on purpose: the process is held inside the
    rewrite (after it read the old rows, while it writes them back) and killed there."""
    path = tmp_path / "run.rrd"
    recording = RunRecording(path, CONFIG)
    for t in range(10):
        recording.at(t)
        recording.iteration(np.array([0.5, 0.5]), 1.0, 1.0, float(t), np.array([0.5, 0.5]))
        recording.flush()
    recording.close()
    code = (
        "import time, rerun as rr\n"
        "def held(*args, **kwargs):\n"
        "    print('rewriting', flush=True); time.sleep(60)\n"
        "rr.send_chunks = held\n"
        "from lab.record.writer import RunRecording\n"
        f"RunRecording({str(path)!r}, {CONFIG!r}, keep_before=6)\n"
    )
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, env=ENV)
    try:
        assert child.stdout.readline() == b"rewriting\n"
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
    assert iterations(path) == list(range(10))  # untouched: the rewrite went beside it


def start(args: list[str]) -> subprocess.Popen:
    command = [sys.executable, "-m", "lab", *args, "--no-progress"]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=ENV)


def iterations(path: Path) -> list[int]:
    """The iterations a recording holds rewards for (none if it cannot be read yet)."""
    try:
        return [int(i) for i in read_run(path).iteration]
    except (ValueError, OSError):
        return []


def test_a_killed_run_keeps_every_iteration_it_had_written(tmp_path):
    rng = random.Random("kill-run")
    for kill in range(KILLS):
        path = tmp_path / f"run-{kill}.rrd"
        args = ["run", "--skills", "oracle", "--truth-layouts", "20", "--max-steps", "50",
                "--iterations", "100000", "--seed", str(kill), "--out", str(path)]  # fmt: skip
        process = start(args)
        assert process.stdout.readline().startswith(b"the oracle's truth")
        time.sleep(rng.uniform(0.0, 2.5))
        seen = iterations(path)  # what it had written just before the kill
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=30)
        after = iterations(path)
        assert after[: len(seen)] == seen, f"kill {kill}: {len(seen)} -> {len(after)}"
        assert after == list(range(len(after))), f"kill {kill}: not 0..{len(after) - 1}"


def test_a_killed_recording_loses_at_most_its_last_second(tmp_path):
    """A writer that says each iteration it logged, killed after a random while: every
    iteration it had logged a second before the kill is in the file."""
    rng = random.Random("kill-second")
    for kill in range(5):
        path = tmp_path / f"second-{kill}.rrd"
        code = (
            "import time, numpy as np\n"
            "from lab.record.writer import RunRecording\n"
            f"recording = RunRecording({str(path)!r}, {CONFIG!r})\n"
            "for t in range(10**6):\n"
            "    recording.at(t)\n"
            "    recording.iteration(np.array([0.5, 0.5]), 1.0, 1.0, 0.0, np.array([0.5, 0.5]))\n"
            "    print(t, flush=True)\n"
            "    time.sleep(0.002)\n"
        )
        child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, env=ENV)
        said: list[tuple[float, int]] = []  # (when, iteration) as the parent heard it

        def listen(child: subprocess.Popen = child, said: list = said) -> None:
            for line in child.stdout:
                said.append((time.monotonic(), int(line)))

        listener = threading.Thread(target=listen)
        listener.start()
        while not said:
            time.sleep(0.01)
        time.sleep(rng.uniform(1.5, 3.0))
        killed_at = time.monotonic()
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
        listener.join(timeout=30)
        logged = max(t for when, t in said if when <= killed_at - 1.0)
        kept = iterations(path)
        assert kept == list(range(len(kept))), f"kill {kill}: not 0..{len(kept) - 1}"
        assert len(kept) > logged, f"kill {kill}: {logged} logged a second before, {len(kept)} kept"


SWEEP = [
    "sweep", "--algorithms", "hoo", "linucb", "--settings", "1", "--seeds", "0", "3",
    "--iterations", "40", "--skills", "oracle", "--truth-layouts", "20", "--max-steps", "50",
    "--checkpoint-every", "4", "--frames-every", "10",
]  # fmt: skip


def checkpointed(out: Path) -> dict[str, int]:
    """Each run's latest checkpointed iteration (its groups split over the workers)."""
    return {name: t for name, (t, _) in saved_runs(out / "checkpoints").items()}


def test_a_sweep_killed_again_and_again_loses_nothing_and_ends_the_same(tmp_path):
    whole = tmp_path / "whole"
    main([*SWEEP, "--out", str(whole), "--no-progress"])
    expected = json.loads((whole / "results.json").read_text())
    out, rng = tmp_path / "killed", random.Random("kill-sweep")
    for kill in range(KILLS):
        process = start([*SWEEP, "--out", str(out)])
        assert process.stdout.readline().startswith(b"sweep of 4 runs"), kill
        time.sleep(rng.uniform(0.0, 2.0))
        before = checkpointed(out)
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=30)
        if process.returncode == 0:  # it had finished: start over, to kill a resume again
            continue
        at = checkpointed(out)
        back = {name: (t, at.get(name, 0)) for name, t in before.items() if at.get(name, 0) < t}
        assert not back, f"kill {kill}: checkpoints went back (from, to): {back}"
        for recording in (out / "runs").glob("*.rrd"):
            saved = at.get(recording.stem, 0)
            if saved:
                read_chunks(recording)  # whole, or cut where the kill fell, never unreadable
                kept = iterations(recording)
                assert kept[:saved] == list(range(saved)), f"kill {kill}: {recording.name}"
    main([*SWEEP, "--out", str(out), "--no-progress"])
    assert json.loads((out / "results.json").read_text()) == expected
    for recording in (out / "runs").glob("*.rrd"):
        assert iterations(recording) == list(range(40)), recording.name
    assert not list(out.rglob("*.partial"))  # a rewrite a kill cut short was redone and renamed
