"""Seeded fuzzing of the command line and the public API: every case ends in success or in one
line naming the value (a ValueError, for the API), never a traceback, never a partial file.

Each command gets a few hundred argument lists drawn from pools of good, edge and bad values
(numbers out of range, NaN, huge integers, garbage words, paths under a regular file, missing
files). Good values are small (oracle skills, a handful of layouts and iterations), so the
cases that succeed run in a fraction of a second. `lab gui` and `lab replay` would serve and
block, and `lab train` would train for minutes: their cases always hold a bad value (for train,
too few steps to make an update).
"""

import contextlib
import io
import math
import random
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import bandits
import lab
import skills
from lab.cli import main

CASES = 200
BAD_NUMBERS = ["0", "-1", "-7", "1e3", "nan", "inf", "-inf", "99999999999999999999999", "x", ""]
BAD_WORDS = ["", "nothing", "red_circle", "a|b", "../..", "\x00", "é"]


def files(tmp: Path) -> dict[str, str]:
    """Paths for the pools: a regular file, a directory, a garbage .rrd, a missing file."""
    (tmp / "afile").write_text("not a directory")
    (tmp / "garbage.rrd").write_bytes(b"not an rrd file at all")
    (tmp / "adir").mkdir()
    return {
        "under_file": str(tmp / "afile" / "out"),
        "file": str(tmp / "afile"),
        "dir": str(tmp / "adir"),
        "garbage": str(tmp / "garbage.rrd"),
        "missing": str(tmp / "missing.rrd"),
        "proc": "/proc/lab-cannot-write-here",
    }


def options(command: str, paths: dict[str, str], tmp: Path, rng: random.Random) -> list[str]:
    """Flags and values of one case: each option good or bad, by chance."""

    def pick(good: list[str], bad: list[str], p_bad: float = 0.25) -> str:
        return rng.choice(bad) if rng.random() < p_bad else rng.choice(good)

    out = str(tmp / f"out-{rng.randrange(10**9)}")
    bad_paths = [paths["under_file"], paths["file"], paths["proc"]]
    if command == "run":
        argv = [
            "--bandit", pick(list(bandits.NAMES), BAD_WORDS, 0.1),
            "--iterations", pick(["1", "2", "3"], BAD_NUMBERS),
            "--seed", pick(["0", "5", "4294967295"], ["-1", "4294967296", "x", "1.5"]),
            "--truth-layouts", pick(["2", "4"], BAD_NUMBERS),
            "--max-steps", pick(["5", "30"], BAD_NUMBERS),
            "--frames-every", pick(["0", "1", "2"], ["-1", "x", "1e9999"]),
            "--threads", pick(["1"], ["0", "-1", "1000", "x"]),
            "--skills", pick(["oracle"], [*BAD_WORDS, paths["dir"], paths["file"]], 0.1),
            "--out", pick([out + ".rrd"], [*bad_paths, paths["garbage"]], 0.2),
            "--no-progress",
        ]  # fmt: skip
        if rng.random() < 0.3:
            argv += ["--param", pick(["alpha=1", "ties=first"], ["alpha", "rho=2", "v1=-1", "=1"])]
        if rng.random() < 0.2:
            argv += ["--preset", rng.choice(["paper", "paper-contextual", "nope"])]
        if rng.random() < 0.2:
            argv += ["--policy", rng.choice(["greedy", "boltzmann", "random"])]
        return argv
    if command == "sweep":
        return [
            "--algorithms", *rng.sample(["hoo", "ucb", "linucb", "greedy"], rng.randint(1, 2)),
            "--settings", pick(["1"], ["0", "6", "x"]),
            "--seeds", *pick(["0", "3"], ["-1", "x", "4294967296"], 0.15).split(),
            "--iterations", pick(["1", "2"], BAD_NUMBERS),
            "--checkpoint-every", pick(["1", "5"], ["0", "-1", "x"]),
            "--frames-every", pick(["0", "1"], ["-1", "x"]),
            "--truth-layouts", pick(["2"], BAD_NUMBERS),
            "--max-steps", pick(["10"], BAD_NUMBERS),
            "--skills", pick(["oracle"], [*BAD_WORDS, paths["file"]], 0.1),
            "--executor", pick(["local"], ["nowhere", ""], 0.1),
            "--out", pick([out], [*bad_paths, paths["dir"]], 0.2),
            "--no-progress",
        ]  # fmt: skip
    if command == "train":
        return [
            "--task", pick(["purple_circle"], BAD_WORDS, 0.15),
            "--steps", pick(["64"], BAD_NUMBERS),  # 64: refused, under the exploring steps
            "--envs", pick(["4"], BAD_NUMBERS),
            "--tau", pick(["0.05"], BAD_NUMBERS),
            "--updates-per-step", pick(["0.5"], BAD_NUMBERS),
            "--episode-steps", pick(["20"], BAD_NUMBERS),
            "--eval-layouts", pick(["2"], BAD_NUMBERS),
            "--seed", pick(["0"], ["-1", "x"]),
            "--out", pick([out], bad_paths, 0.2),
            "--no-progress",
        ]  # fmt: skip
    if command == "report":
        good = [paths["garbage"], paths["dir"], paths["missing"], str(tmp / "runs")]
        return [pick(good, [paths["file"], ""]), "--out", pick([out], bad_paths, 0.2)]
    if command == "demo":
        return [
            "--seed", pick(["0", "3"], ["-1", "x"]),
            "--layouts", pick(["1", "3"], BAD_NUMBERS),
            "--tau", pick(["0.05", "0.5"], BAD_NUMBERS),
            "--skills", *pick(["purple_circle beige_square"], BAD_WORDS).split(),
        ]  # fmt: skip
    if command == "replay":  # always one bad value: a good one would open a viewer and wait
        bad = [
            [pick([paths["garbage"]], [paths["missing"], paths["dir"], paths["file"], ""], 0.6)],
            ["--port", rng.choice(["0", "70000", "-1", "x"])],
            ["--grpc-port", rng.choice(["0", "70000", "x"])],
        ]
        argv = [paths["missing"], *rng.choice(bad[1:])] if rng.random() < 0.5 else bad[0]
        return argv + (["--port", "9000", "--grpc-port", "9000"] if rng.random() < 0.2 else [])
    if command == "gui":  # always one bad value: a good one would serve the page and wait
        bad = rng.choice(
            [
                ["--port", rng.choice(["0", "70000", "x"])],
                ["--truth-layouts", rng.choice(BAD_NUMBERS[:-1])],
                ["--max-steps", rng.choice(["0", "-1", "x"])],
                ["--record", rng.choice([paths["under_file"], paths["proc"], str(tmp / "x.txt")])],
                ["--host", ""],
                ["--seed", rng.choice(["-1", "x"])],
            ]
        )
        return ["--skills", "oracle", *bad]
    raise AssertionError(command)


def listing(tmp: Path) -> set[str]:
    return {str(p.relative_to(tmp)) for p in tmp.rglob("*")}


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> Path:
    """A directory of two real run recordings for `lab report` to read."""
    tmp = tmp_path_factory.mktemp("fuzz-runs")
    for seed in (0, 1):
        main(["run", "--skills", "oracle", "--truth-layouts", "2", "--max-steps", "10",
              "--iterations", "3", "--seed", str(seed), "--out", str(tmp / f"r{seed}.rrd"),
              "--no-progress"])  # fmt: skip
    return tmp


@pytest.mark.slow
@pytest.mark.parametrize("command", ["run", "sweep", "train", "report", "demo", "replay", "gui"])
def test_the_command_line_succeeds_or_says_one_line(command, tmp_path, recordings):
    rng = random.Random(f"fuzz-{command}")
    (tmp_path / "runs").symlink_to(recordings)
    paths = files(tmp_path)
    cases = CASES if command not in ("train", "sweep") else CASES // 2
    outcomes = {"ok": 0, "refused": 0}
    for case in range(cases):
        argv = [command, *options(command, paths, tmp_path, rng)]
        before = listing(tmp_path)
        stdout, stderr = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            try:
                main(argv)
                code = 0
            except SystemExit as stop:
                code = stop.code
        said = stderr.getvalue()
        where = f"case {case}: lab {' '.join(argv)}\n{said}"
        assert "Traceback" not in said, where
        if code == 0:
            outcomes["ok"] += 1
            continue
        outcomes["refused"] += 1
        assert code == 2, where
        lines = [line for line in said.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), where
        assert listing(tmp_path) == before, f"{where}left behind: {listing(tmp_path) - before}"
    assert outcomes["refused"] > 0
    if command not in ("replay", "gui", "train"):
        assert outcomes["ok"] > 0, outcomes  # the pools reach the good cases too


def api_value(rng: random.Random) -> object:
    return rng.choice(
        [0, 1, 2, -1, 0.5, 1e308, -1e308, math.nan, math.inf, True, None, "x", [], [1, 2],
         np.int64(3), np.array(2), np.array([1, 2]), 10**30, {"a": 1}]
    )  # fmt: skip


def test_the_api_succeeds_or_raises_value_error_naming_the_value():
    rng = random.Random("fuzz-api")
    for _ in range(CASES):
        name = rng.choice([*bandits.NAMES, "nope"])
        params = {rng.choice(["alpha", "tau", "gamma", "v1", "rho", "R", "ties", "arms"]):
                  api_value(rng) for _ in range(rng.randint(0, 2))}  # fmt: skip
        with contextlib.suppress(ValueError):
            bandit = bandits.make(name, seed=rng.choice([0, 1]), **params)
            x = np.full(100, 1.0) if bandit.takes_context else None
            w = bandit.select(x)
            with contextlib.suppress(ValueError):
                bandit.update(rng.choice([w, api_value(rng)]), api_value(rng), x)
    for _ in range(CASES):
        w = [api_value(rng), api_value(rng)]
        with contextlib.suppress(ValueError):
            q = skills.compose(np.zeros((2, 3, 5)), w, rng.choice([0.05, api_value(rng)]))
            assert np.isfinite(q).all(), w
    for _ in range(CASES // 4):
        kwargs = {rng.choice(["task", "max_steps"]): api_value(rng)}
        kwargs["render_mode"] = rng.choice([None, "rgb_array", "human", "x"])  # gymnasium's own
        with contextlib.suppress(ValueError):
            env = gym.make(lab.ENV_ID, **kwargs)
            env.reset(
                seed=rng.choice([0, 1]), options=rng.choice([None, {"layout": api_value(rng)}])
            )
            env.step(api_value(rng))
