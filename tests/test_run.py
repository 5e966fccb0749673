"""Algorithm 1 (`lab.loop.runs.Runs`): runs together equal runs alone, the truth is exact,
recordings hold the design's entity paths, and killed or interrupted runs leave readable files."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rerun as rr
from conftest import STOPPED
from rerun.chunk import RrdReader

from lab.loop.preferences import Preference
from lab.loop.reference import play_run
from lab.loop.runs import Runs
from lab.loop.sources import load_source
from lab.loop.specs import RunSpec
from lab.loop.truth import Play, Truth
from lab.oracle.evaluate import play_greedy
from lab.record.reader import read_run, recording_id
from skills import compose

ORACLE = load_source("oracle")
TRUTH = Truth(ORACLE, n_layouts=200)


def scalars(path, entity: str) -> np.ndarray:
    """The entity's Scalars in iteration order (its static styling has none)."""
    batches = [c.to_record_batch() for c in RrdReader(path).stream().filter(content=entity)]
    points = [
        (t, v[0])
        for b in batches
        if "Scalars:scalars" in b.schema.names
        for t, v in zip(
            b.column("iteration").to_pylist(), b.column("Scalars:scalars").to_pylist(), strict=True
        )
    ]
    return np.array([v for _, v in sorted(points)])


def rows(path, entity: str) -> int:
    return sum(
        c.to_record_batch().num_rows for c in RrdReader(path).stream().filter(content=entity)
    )


def play(specs, iterations, record_to=lambda spec: None):
    runs = Runs(specs, ORACLE, TRUTH, max_steps=200, record_to=record_to)
    for _ in range(iterations):
        runs.step_all()
    runs.close()
    return runs


SPECS = [
    RunSpec("ucb", {"alpha": 1.0}, seed=3),
    RunSpec("hoo", {"v1": 0.2, "rho": 0.8}, seed=5),
    RunSpec("linucb", {"alpha": 2.0}, seed=7, preset="paper-contextual"),
    RunSpec("zooming", {"alpha": 1.0}, seed=9),
]


def test_runs_advanced_together_equal_each_run_alone():
    together = play(SPECS, 15)
    for i, spec in enumerate(SPECS):
        alone = play([spec], 15)
        assert together.rewards[i] == alone.rewards[0]
        np.testing.assert_array_equal(together.regret[i], alone.regret[0])
        assert together.bandits[i].state_dict() == alone.bandits[0].state_dict()


@pytest.mark.parametrize("source", ["oracle", "shipped"])
def test_runs_equal_the_plain_reference_loop(source):
    """Batched Runs against `play_run`: one env, one episode, one forward pass at a time."""
    skills_source = ORACLE if source == "oracle" else load_source("shipped")
    truth = TRUTH if source == "oracle" else Truth(skills_source, n_layouts=50, max_steps=200)
    specs = SPECS if source == "oracle" else SPECS[:2]
    iterations = 12 if source == "oracle" else 4
    runs = Runs(specs, skills_source, truth, max_steps=200)
    for _ in range(iterations):
        runs.step_all()
    runs.close()
    for i, spec in enumerate(specs):
        returns, regrets = play_run(spec, skills_source, truth, iterations, max_steps=200)
        assert runs.rewards[i] == returns
        assert runs.regrets[i] == regrets


def test_greedy_games_cut_short_in_a_cycle_score_as_played_to_the_step_limit():
    """Under max-weighted an edge weight leaves max(Q, 0): ties, and the agent cycles until the
    step limit. Runs stops such a game when its agent comes back to a cell, the reference loop
    plays it out: the same returns, with some games that cycled to the limit among them."""
    truth = Truth(ORACLE, n_layouts=50, max_steps=200, play=Play(rule="max-weighted"))
    specs = [RunSpec("ucb", {"alpha": 1.0}, seed=3), RunSpec("exp3", {"gamma": 0.5}, seed=4)]
    runs = Runs(specs, ORACLE, truth, max_steps=200)
    for _ in range(30):
        runs.step_all()
    runs.close()
    for i, spec in enumerate(specs):
        returns, regrets = play_run(spec, ORACLE, truth, 30, max_steps=200)
        assert runs.rewards[i] == returns
        assert runs.regrets[i] == regrets
    cycled = [r for rewards in runs.rewards for r in rewards if r == pytest.approx(-0.1 * 200)]
    assert len(cycled) >= 2


def test_the_truth_is_the_mean_return_of_playing_in_the_env():
    source = load_source("shipped")
    truth = Truth(source, n_layouts=60)
    values = Preference("paper", 0).values()
    for w in (0.0, 0.3, 1.0):
        q = lambda frames, w=w: compose(source.q(frames, None), [w, 1 - w], source.tau)  # noqa: E731
        returns, *_ = play_greedy(q, truth.layouts, "purple_circle|beige_square")
        assert truth.mean_return(w, values, 0.1) == pytest.approx(returns.mean(), abs=1e-9)


def test_contextual_values_move_the_best_weight_with_the_context():
    preference = Preference("paper-contextual", seed=11)
    direction = preference._direction()
    high = np.clip(2.5 + 2.5 * np.sign(direction), 0, 5)
    low = 5 - high
    assert preference.values(high)[0] > 0.99 and preference.values(low)[0] < -0.99
    high_w, low_w = (TRUTH.best(preference.values(x), 0.1).midpoint for x in (high, low))
    assert high_w > low_w


def test_a_recording_holds_the_design_entity_paths(tmp_path):
    rr.set_strict_mode(True)
    runs = play(SPECS, 6, record_to=lambda spec: tmp_path / f"{spec.name}.rrd")
    ucb, hoo, linucb, zooming = (tmp_path / f"{spec.name}.rrd" for spec in SPECS)
    chunk = next(iter(RrdReader(ucb).stream().filter(content="/config")))
    config = json.loads(chunk.to_record_batch().column("TextDocument:text").to_pylist()[0][0])
    assert (
        config["bandit"] == "ucb" and config["seed"] == 3 and config["skills"] == list(ORACLE.names)
    )
    assert 0 <= config["oracle"]["best_weight"] <= 1 and len(config["oracle"]["mu"]) == 101
    np.testing.assert_allclose(scalars(ucb, "/bandit/reward"), runs.rewards[0])
    means = [np.mean(runs.rewards[0][: t + 1]) for t in range(6)]  # bit for bit: np.mean's sums
    np.testing.assert_array_equal(scalars(ucb, "/bandit/mean_reward"), means)
    np.testing.assert_allclose(scalars(ucb, "/bandit/regret")[-1], runs.regret[0])
    weights = scalars(ucb, "/bandit/weight/purple_circle") + scalars(
        ucb, "/bandit/weight/beige_square"
    )
    np.testing.assert_allclose(weights, 1.0)
    assert rows(ucb, "/bandit/arms") == 6 and rows(hoo, "/bandit/hoo/tree") == 6
    assert rows(linucb, "/bandit/context") == 6 and rows(hoo, "/bandit/context") == 0
    assert rows(ucb, "/env/frame") > 6 and rows(ucb, "/q/composed") == 6
    assert rows(zooming, "/bandit/zooming/arms") == 6 and rows(zooming, "/bandit/arms") == 0


def run_in_subprocess(tmp_path, *args):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    command = [sys.executable, "-m", "lab", "run", "--skills", "oracle", "--truth-layouts", "100"]
    return subprocess.Popen(
        [*command, *args, "--out", str(tmp_path / "run.rrd"), "--no-progress"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def wait_for_rows(path, entity, n, timeout=90.0):
    """Until the file holds `n` values of the entity's Scalars (its static styling not counted)."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if path.exists():
            try:
                if len(scalars(path, entity)) >= n:
                    return
            except (OSError, ValueError, RuntimeError):  # read while being written
                pass
        time.sleep(0.5)
    raise AssertionError(f"{path} never held {n} rows of {entity}")


def wait_for_iterations(path, n, timeout=90.0):
    """Until the file holds `n` whole iterations (every entity of each: its entities' chunks
    reach the file each on its own time, so one entity's rows are not enough)."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        try:
            if path.exists() and read_run(path).done >= n:
                return
        except (OSError, ValueError, RuntimeError):  # read while being written
            pass
        time.sleep(0.5)
    raise AssertionError(f"{path} never held {n} whole iterations")


def test_a_killed_run_leaves_a_file_readable_to_its_last_iteration(tmp_path):
    process = run_in_subprocess(tmp_path, "--iterations", "100000")
    wait_for_iterations(tmp_path / "run.rrd", 5)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    run = read_run(tmp_path / "run.rrd")  # a cut mid-message is read up to the cut
    assert run.done >= 5 and run.done == len(run.reward) == len(run.regret)
    assert run.config["bandit"] == "hoo"


def test_ctrl_c_closes_the_recording_and_says_where_it_is(tmp_path):
    process = run_in_subprocess(tmp_path, "--iterations", "100000")
    wait_for_rows(tmp_path / "run.rrd", "/bandit/reward", 3)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=60)
    assert process.returncode in STOPPED, out + err  # stopped, not finished: not 0
    assert "stopped after" in out and str(tmp_path / "run.rrd") in out
    assert len(scalars(tmp_path / "run.rrd", "/bandit/reward")) >= 3


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ("--bandit", "ucb", "--param", "rho=0.5"),
            "ucb takes no parameter 'rho'; its parameters: alpha, arms, ties",
        ),
        (("--bandit", "ucb", "--param", "alpha"), "is written NAME=VALUE, got 'alpha'"),
        (("--bandit", "linucb", "--preset", "paper"), "needs a contextual preset such as"),
        (("--bandit", "hoo", "--preset", "contextual-positive"), "needs a context-free preset"),
        (("--preset", "unequal:dv=9"), "dv"),
        (("--values", "purple_circle=1", "--preset", "paper"), "drop --preset paper"),
        (("--bandit", "hoo", "--param", "rho=1.5"), "rho"),
        (("--skills", "/no/such/dir"), "--skills must be shipped, oracle or a skill directory"),
    ],
)
def test_run_mistakes_print_one_line_and_exit_2(args, message, tmp_path):
    """In a directory of its own: a recordings/ left by an earlier `lab run` (the README's first
    command) is not what these mistakes are about."""
    command = [sys.executable, "-m", "lab", "run", *args]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert result.returncode == 2 and message in result.stderr, result.stderr
    assert result.stderr.count("\n") == 1


@pytest.mark.slow
def test_a_second_writer_of_a_recording_is_refused_and_an_existing_one_kept(tmp_path):
    first = run_in_subprocess(tmp_path, "--iterations", "100000")
    wait_for_rows(tmp_path / "run.rrd", "/bandit/reward", 2)
    try:
        second = run_in_subprocess(tmp_path, "--iterations", "3", "--seed", "2", "--force")
        _, err = second.communicate(timeout=120)
        assert second.returncode == 2 and err.count("\n") == 1, err
        assert f"being written by another process (pid {first.pid})" in err
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=60)
    assert not (tmp_path / "run.rrd.lock").exists()
    kept = read_run(tmp_path / "run.rrd")
    again = run_in_subprocess(tmp_path, "--iterations", "3", "--seed", "2")
    _, err = again.communicate(timeout=120)
    assert again.returncode == 2 and "run.rrd exists: --force overwrites it" in err, err
    assert read_run(tmp_path / "run.rrd").done == kept.done and kept.config["seed"] == 0
    forced = run_in_subprocess(tmp_path, "--iterations", "3", "--seed", "2", "--force")
    forced.communicate(timeout=120)
    assert forced.returncode == 0 and read_run(tmp_path / "run.rrd").config["seed"] == 2


def test_ctrl_c_in_the_start_up_is_one_line(tmp_path):
    """Ctrl-C while the truth's value maps are computed (an empty cache: tens of seconds)."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "XDG_CACHE_HOME": str(tmp_path / "cache")}
    command = [sys.executable, "-m", "lab", "run", "--skills", "shipped", "--no-progress"]
    process = subprocess.Popen(
        [*command, "--out", str(tmp_path / "run.rrd")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    assert process.stdout.readline().startswith("the oracle's truth: value maps")  # seconds long
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=60)
    assert process.returncode in STOPPED, out + err
    assert err == "lab run: stopped by Ctrl-C\n", err


def test_each_skills_series_has_its_objects_colour(tmp_path):
    play(SPECS[:1], 2, record_to=lambda spec: tmp_path / "run.rrd")
    colours = {}
    for chunk in RrdReader(str(tmp_path / "run.rrd")).stream():
        batch = chunk.to_record_batch()
        if "SeriesLines:colors" in batch.schema.names:
            packed = batch.column("SeriesLines:colors")[0].as_py()[0]
            colours[str(chunk.entity_path)] = packed >> 8  # 0xRRGGBBAA
    purple, beige = 0xA349A4, 0xE0D1AF  # lab.env.game.COLOURS, as the board draws them
    assert colours["/bandit/weight/purple_circle"] == purple
    assert colours["/bandit/weight/beige_square"] == beige
    assert colours["/bandit/estimate/purple_circle"] == purple


def markers(path) -> dict[int, tuple]:
    """The estimate markers on the mu(w) curve: iteration -> (position, label, radius, colour)."""
    found = {}
    for chunk in RrdReader(str(path)).stream().filter(content="/oracle/curve/estimate"):
        batch = chunk.to_record_batch()
        for row in batch.to_pylist():
            found[row["iteration"]] = tuple(
                row[f"Points2D:{name}"][0] for name in ("positions", "labels", "radii", "colors")
            )
    return found


def test_a_batched_recording_holds_the_estimate_markers_a_live_one_draws(tmp_path):
    """Held until a flush and sent as columns (a sweep's recordings), the bandit's estimates
    on the mu(w) curve are the markers a live run logs one by one, at the same iterations."""
    drawn = {}
    for batched in (False, True):
        runs = Runs(
            SPECS[:2],
            ORACLE,
            TRUTH,
            max_steps=200,
            record_to=lambda spec, b=batched: tmp_path / f"{spec.bandit}-{b}.rrd",
            batched=batched,
        )
        for t in range(30):
            runs.step_all()
            if batched and t == 14:
                runs.flush()  # a checkpoint's flush: the markers held so far go out
        runs.close()
        drawn[batched] = [markers(tmp_path / f"{spec.bandit}-{batched}.rrd") for spec in SPECS[:2]]
    assert drawn[True] == drawn[False]
    assert all(len({label for _, label, _, _ in m.values()}) > 1 for m in drawn[True])


def test_runs_of_one_name_get_recording_ids_of_their_own(tmp_path):
    ids = []
    for k in range(2):
        play(SPECS[:1], 1, record_to=lambda spec, k=k: tmp_path / f"{k}.rrd")
        ids.append(recording_id(tmp_path / f"{k}.rrd"))
    name = SPECS[0].name
    assert ids[0] != ids[1] and all(i.startswith(f"{name}-") for i in ids)


def test_the_recorded_value_maps_of_learned_skills_are_their_maps_read_through_tiles():
    """A recording's value maps come from the skills' tile reading (fast), the truth's from
    their frames: the two agree to float rounding."""
    from lab.env.game import random_layouts

    source = load_source("shipped", names=("purple_circle", "beige_square", "blue_circle"))
    layouts = random_layouts(np.random.default_rng(7), 5)
    shown, exact = source.maps_to_show(layouts), source.maps(layouts)
    assert shown.shape == exact.shape == (3, 5, 58, 5)
    np.testing.assert_allclose(shown, exact, atol=1e-5, rtol=0)
