"""`lab report` on real recordings written by `RunRecording`: synthetic numbers in, the same
numbers (computed here independently) out in report.md, valid PNG figures, and killed, cut,
garbage and foreign files handled one line each."""

import contextlib
import io
import os
import signal
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from matplotlib.image import imread
from rerun.chunk import RrdReader

from lab.commands.report import ReportSettings, find_recordings, main
from lab.record.reader import read_run
from lab.record.sinks import SCRATCH_PREFIX, STALE_SECONDS, compact
from lab.record.writer import RunRecording

SKILLS = ["purple_circle", "beige_square"]
GRID = np.linspace(0.0, 1.0, 11)  # the first skill's weight of each of the 11 arms
MU = 0.4 - 2.0 * (GRID - 0.5) ** 2  # the oracle's mean reward of each arm
ITERATIONS = 50
KILLED_AT = 37
SETTINGS = {  # name: bandit and params; each is run with seeds 0, 1, 2
    "ucb-a1": ("ucb", {"alpha": 1.0, "arms": None, "n_skills": 2, "ties": "random"}),
    "ucb-a2": ("ucb", {"alpha": 2.0, "arms": None, "n_skills": 2, "ties": "random"}),
    "hoo": ("hoo", {"v1": 1.0, "rho": 0.5}),
    "zooming": ("zooming", {"horizon": 50}),
    "linucb": ("linucb", {"alpha": 1.0}),  # contextual: no oracle curve, a context per iteration
}
SEEDS = (0, 1, 2)
ROOT = Path(__file__).resolve().parents[1]


def synthetic(setting: str, seed: int) -> dict[str, np.ndarray]:
    """A run's series, made up but deterministic: arms drawn at random, rewards around mu."""
    rng = np.random.default_rng([zlib.crc32(setting.encode()), seed])
    arm = rng.integers(0, len(GRID), ITERATIONS)
    reward = MU[arm] + rng.normal(0.0, 0.1, ITERATIONS)
    return {
        "arm": arm,
        "reward": reward,
        "mean_reward": np.cumsum(reward) / np.arange(1, ITERATIONS + 1),
        "regret": np.cumsum(MU.max() - MU[arm]),
        "estimate": rng.uniform(0.3, 0.7, ITERATIONS),
        "mean_weight": np.cumsum(GRID[arm]) / np.arange(1, ITERATIONS + 1),
    }


def config(setting: str, seed: int) -> dict:
    """A run's /config, as `lab run` writes it."""
    bandit, params = SETTINGS[setting]
    config = {
        "name": f"{setting}-seed{seed}",
        "bandit": bandit,
        "params": params,
        "seed": seed,
        "preset": "paper-contextual" if bandit == "linucb" else "paper",
        "skills": SKILLS,
        "iterations": ITERATIONS,
    }
    if bandit != "linucb":
        config["oracle"] = {
            "w": GRID.tolist(),
            "mu": MU.tolist(),
            "best_weight": 0.5,
            "best_mean_reward": float(MU.max()),
        }
    return config


def write_run(path: str, setting: str, seed: int, hang_after: int | None = None) -> None:
    """Record a synthetic run; with `hang_after`, stop there (flushed) and wait to be killed."""
    rr.set_strict_mode(True)
    bandit = SETTINGS[setting][0]
    data = synthetic(setting, seed)
    recording = RunRecording(path, config(setting, seed))
    for t in range(ITERATIONS):
        recording.at(t)
        w, e, m = GRID[data["arm"][t]], data["estimate"][t], data["mean_weight"][t]
        recording.iteration(
            np.array([w, 1 - w]),
            data["reward"][t],
            data["mean_reward"][t],
            data["regret"][t],
            np.array([e, 1 - e]),
            np.array([m, 1 - m]),
        )
        if bandit in ("ucb", "linucb"):
            counts = np.bincount(data["arm"][: t + 1], minlength=len(GRID))
            recording.arms(counts, np.stack([GRID, 1 - GRID], axis=1))
            if bandit == "linucb":
                recording.context(np.full(100, t % 5, dtype=float))
        elif bandit == "hoo":
            recording.hoo_tree(
                {
                    "lo": np.array([[0.0], [0.0], [0.5]]),
                    "hi": np.array([[1.0], [0.5], [1.0]]),
                    "depth": np.array([0, 1, 1]),
                    "count": np.array([t + 1, t // 2, t - t // 2]),
                    "mean": np.array([0.1, np.nan, 0.3]),
                    "U": np.array([1.0, np.inf, 2.0]),
                    "B": np.array([1.0, np.inf, 2.0]),
                }
            )
        else:
            recording.zooming_arms(
                {
                    "points": np.array([[w], [e]]),
                    "means": np.array([0.2, np.nan]),
                    "radii": np.array([0.1, 0.2]),
                    "counts": np.array([t + 1, 0]),
                }
            )
        recording.flush()
        if t + 1 == hang_after:
            print("flushed", flush=True)
            time.sleep(120)
    recording.close()


def write_killed_run(path: Path) -> None:
    """A real killed run: a process records KILLED_AT iterations, then is SIGKILLed."""
    code = f"from test_report import write_run; write_run({str(path)!r}, 'ucb-a1', 3, {KILLED_AT})"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "tests"), str(ROOT)])}
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, env=env)
    try:
        assert child.stdout.readline() == b"flushed\n"
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()


def expected_rates(setting: str, killed: bool) -> str:
    """`first → last`: regret per iteration over each run's first and last tenth, across seeds."""
    regrets = [synthetic(setting, seed)["regret"] for seed in SEEDS]
    if killed:
        regrets.append(synthetic(setting, 3)["regret"][:KILLED_AT])
    tenths = [max(1, len(r) // 10) for r in regrets]
    first = [r[k - 1] / k for r, k in zip(regrets, tenths, strict=True)]
    last = [(r[-1] - r[-1 - k]) / k for r, k in zip(regrets, tenths, strict=True)]
    return " → ".join(f"{np.mean(v):.4f} ± {np.std(v):.4f}" for v in (first, last))


DIGITS = {"mean_reward": 4, "regret": 2, "estimate": 3, "mean_weight": 3}
"""The decimals the table gives each column."""


def expected(setting: str, series: str, killed: bool) -> str:
    """`mean ± std` across seeds of the series' last value, from the synthetic data."""
    finals = [synthetic(setting, seed)[series][-1] for seed in SEEDS]
    if killed:
        finals.append(synthetic(setting, 3)[series][KILLED_AT - 1])
    digits = DIGITS[series]
    return f"{np.mean(finals):.{digits}f} ± {np.std(finals):.{digits}f}"


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> Path:
    """15 complete runs (5 settings x 3 seeds, some in a subdirectory), one killed, 4 bad files."""
    folder = tmp_path_factory.mktemp("recordings")
    (folder / "continuous").mkdir()
    for setting in SETTINGS:
        for seed in SEEDS:
            sub = "continuous" if setting in ("hoo", "zooming") else ""
            write_run(str(folder / sub / f"{setting}-{seed}.rrd"), setting, seed)
    write_killed_run(folder / "ucb-a1-3-killed.rrd")
    (folder / "garbage.rrd").write_bytes(b"not a recording " * 300)
    whole = (folder / "continuous" / "zooming-0.rrd").read_bytes()
    (folder / "truncated.rrd").write_bytes(whole[:300])  # cut inside /config: nothing to recover
    foreign = rr.RecordingStream("someone-else", recording_id="foreign")
    foreign.save(folder / "foreign.rrd")
    foreign.log("/points", rr.Points2D([[0.0, 1.0]]))
    foreign.flush()
    foreign.disconnect()
    RunRecording(folder / "empty-run.rrd", config("ucb-a1", 9)).close()
    return folder


@pytest.fixture(scope="module")
def reported(recordings, tmp_path_factory) -> tuple[Path, str, str]:
    """The report of all the recordings: its folder, stdout and stderr."""
    out = tmp_path_factory.mktemp("report")
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        main(ReportSettings(paths=(str(recordings),), out=str(out)))
    return out, stdout.getvalue(), stderr.getvalue()


def table(markdown: str) -> dict[tuple[str, str], list[str]]:
    """report.md's table rows, keyed by (bandit, params)."""
    rows = [line.strip("|").split(" | ") for line in markdown.splitlines() if line.startswith("| ")]
    header, *body = rows
    assert header[0].strip() == "preset"
    return {(row[1], row[2]): [cell.strip() for cell in row] for row in body}


def test_read_run_gives_back_the_series_recorded(recordings):
    run = read_run(recordings / "ucb-a2-1.rrd")
    data = synthetic("ucb-a2", 1)
    assert run.config["name"] == "ucb-a2-seed1" and run.config["params"] == SETTINGS["ucb-a2"][1]
    assert np.array_equal(run.iteration, np.arange(ITERATIONS))
    for series in ("reward", "mean_reward", "regret", "estimate"):
        np.testing.assert_allclose(getattr(run, series), data[series], rtol=0, atol=1e-12)
    assert np.array_equal(run.arm_counts, np.bincount(data["arm"], minlength=len(GRID)))
    assert (run.done, run.planned) == (ITERATIONS, ITERATIONS)
    assert read_run(recordings / "continuous" / "hoo-0.rrd").arm_counts is None


def test_a_killed_run_reads_up_to_its_last_flushed_iteration(recordings):
    path = recordings / "ucb-a1-3-killed.rrd"
    with pytest.warns(Warning, match="no footer"), pytest.raises(RuntimeError, match="footer"):
        RrdReader(path).store()  # really killed: the file has no footer
    run = read_run(path)
    assert (run.done, run.planned) == (KILLED_AT, ITERATIONS)
    data = synthetic("ucb-a1", 3)
    np.testing.assert_allclose(run.mean_reward, data["mean_reward"][:KILLED_AT], atol=1e-12)
    assert np.array_equal(run.arm_counts, np.bincount(data["arm"][:KILLED_AT], minlength=11))


def test_the_table_has_a_row_per_setting_with_the_numbers_of_the_runs(reported):
    out, stdout, _ = reported
    rows = table((out / "report.md").read_text())
    settings = {  # the rows expected, in order: presets, then the paper's bandit order
        ("ucb", "alpha=1"): "ucb-a1",
        ("ucb", "alpha=2"): "ucb-a2",
        ("zooming", "horizon=50"): "zooming",
        ("hoo", "rho=0.5, v1=1"): "hoo",
        ("linucb", "alpha=1"): "linucb",
    }
    assert list(rows) == list(settings)
    for (bandit, params), row in rows.items():
        setting = settings[bandit, params]
        killed = setting == "ucb-a1"
        assert row[0] == ("paper-contextual" if bandit == "linucb" else "paper")
        assert row[3] == ("4 (0-3)" if killed else "3 (0-2)")
        assert row[4] == ("50 (seed 3 stopped at 37/50)" if killed else "50")
        assert row[5] == expected(setting, "mean_reward", killed=killed)
        assert row[6] == expected(setting, "regret", killed=killed)
        assert row[7] == expected_rates(setting, killed=killed)
        assert row[8] == ("—" if bandit == "linucb" else expected(setting, "estimate", killed))
        assert row[9] == ("—" if bandit == "linucb" else expected(setting, "mean_weight", killed))
        assert row[10] == ("—" if bandit == "linucb" else "0.50")
    assert stdout == f"report of 16 runs in 5 settings: {out / 'report.md'}\n"


def test_each_bad_file_is_one_line_on_stderr_and_named_in_the_report(reported, recordings):
    out, _, stderr = reported
    lines = stderr.splitlines()
    assert len(lines) == 4
    assert lines[:3] == [
        f"skipped {recordings / 'empty-run.rrd'}: no iterations recorded (stopped at 0/50)",
        f"skipped {recordings / 'foreign.rrd'}: no /config (not a lab run's recording)",
        f"skipped {recordings / 'garbage.rrd'}: "
        'Not an RRD file: expected FourCC header "RRF2", got "not "',
    ]
    truncated = recordings / "truncated.rrd"
    assert lines[3].startswith(f"skipped {truncated}: truncated mid-message (")
    assert "exceeds file size" in lines[3] and "rerun rrd optimize --continue-on-error" in lines[3]
    markdown = (out / "report.md").read_text()
    files_not_read = markdown[markdown.index("## Files not read") :]
    assert files_not_read.count("\n- ") == 4 and str(truncated) in files_not_read


def test_figures_are_valid_pngs_embedded_in_the_report(reported):
    out, _, _ = reported
    markdown = (out / "report.md").read_text()
    for name in ("bandits.png", "mean_reward.png", "arms.png", "estimates.png", "regret.png"):
        data = (out / name).read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 10_000, name
        pixels = imread(out / name)
        assert pixels.shape[0] > 200 and pixels.shape[1] > 400 and pixels.std() > 0.05, name
        assert f"]({name})" in markdown


def test_without_continuous_bandits_there_is_no_estimates_figure(recordings, tmp_path, capsys):
    (tmp_path / "estimates.png").write_bytes(b"stale")
    with pytest.raises(ValueError, match="estimates.png exists: --force overwrites it"):
        main(ReportSettings(paths=(str(recordings / "ucb-a2-0.rrd"),), out=str(tmp_path)))
    main(ReportSettings(paths=(str(recordings / "ucb-a2-0.rrd"),), out=str(tmp_path), force=True))
    assert not (tmp_path / "estimates.png").exists()
    assert {p.name for p in tmp_path.iterdir()} == {
        "bandits.png",
        "mean_reward.png",
        "arms.png",
        "regret.png",
        "report.md",
    }
    rows = table((tmp_path / "report.md").read_text())
    assert rows[("ucb", "alpha=2")][3:5] == ["1 (0)", "50"]
    assert capsys.readouterr().err == ""


def test_nothing_readable_is_a_clear_error(recordings, tmp_path, capsys):
    with pytest.raises(ValueError, match=f"no .rrd files in {tmp_path}"):
        main(ReportSettings(paths=(str(tmp_path),), out=str(tmp_path / "out")))
    with pytest.raises(
        ValueError, match="none of the 1 recordings in .*garbage.rrd could be read: .*Not an RRD"
    ):
        main(ReportSettings(paths=(str(recordings / "garbage.rrd"),), out=str(tmp_path)))
    assert capsys.readouterr().err == ""  # the reason is in the error's one line
    with pytest.raises(FileNotFoundError, match="no such recording file or directory: nowhere"):
        main(ReportSettings(paths=("nowhere",), out=str(tmp_path)))


def mid_message(data: bytes, fraction: float) -> int:
    """An offset in the middle of the payload of the message that holds `fraction` of an .rrd:
    after the 12-byte file header, each message is (kind, length) as two little-endian u64,
    then its payload. (A cut at a fixed fraction can land on a boundary: the recordings' random
    ids change the compressed sizes.)"""
    target, start = int(len(data) * fraction), 12
    while True:
        length = int.from_bytes(data[start + 8 : start + 16], "little")
        end = start + 16 + length
        if end > target and length > 1:
            return start + 16 + length // 2
        start = end


def test_a_file_cut_mid_message_is_read_up_to_the_cut(tmp_path):
    """A run killed while writing leaves many small chunks (a finished one is compacted): cut
    one in the middle, and what precedes it reads back."""
    path = tmp_path / "running.rrd"
    recording = RunRecording(path, config("ucb-a1", 0))
    rewards = np.linspace(-1.0, 1.0, 50)
    for t, reward in enumerate(rewards):
        recording.at(t)
        recording.iteration(np.array([0.5, 0.5]), reward, reward, 0.0, np.array([0.5, 0.5]))
        recording.flush()
    whole = path.read_bytes()
    recording.close()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(whole[: mid_message(whole, 0.6)])
    with pytest.raises(RuntimeError, match="exceeds file size"):
        RrdReader(cut).stream().collect()
    run = read_run(cut)
    assert 0 < run.done < len(rewards)
    np.testing.assert_array_equal(run.reward, rewards[: run.done])


def uncompacted(paths: list[Path]) -> list[tuple[int, object]]:
    """Finished recordings of a run each at `paths`, not yet compacted: their chunks as written
    and the run each holds."""
    for seed, path in enumerate(paths):
        recording = RunRecording(path, config("ucb-a1", seed))
        for t, reward in enumerate(np.linspace(-1.0, 1.0, 20) + seed):
            recording.at(t)
            recording.iteration(np.array([0.5, 0.5]), reward, reward, 0.0, np.array([0.5] * 2))
            recording.flush()  # chunks per flush, as a long run's file holds
        recording.close(compacted=False)
    return [(stored_chunks(p), read_run(p)) for p in paths]


def stored_chunks(path: Path) -> int:
    return len(list(RrdReader(path).stream()))  # as written: `read_chunks` would merge them


def assert_compacted(paths: list[Path], written: list[tuple[int, object]]) -> None:
    for path, (chunks, run) in zip(paths, written, strict=True):
        again = read_run(path)
        assert stored_chunks(path) < chunks, path
        assert again.config == run.config and again.done == run.done == 20
        np.testing.assert_array_equal(again.reward, run.reward)


def test_recordings_compacted_together_each_keep_what_they_held_in_fewer_chunks(tmp_path):
    """One `rrd optimize` for a folder's files, whatever their names: each is rewritten in
    place, in fewer chunks, with the same run in it; no scratch folder is left beside them."""
    paths = [tmp_path / name for name in ("a.rrd", "b.rrd", "run.out", "LOUD.RRD")]
    written = uncompacted(paths)
    compact(*paths, paths[0])  # a path given twice is compacted once
    assert sorted(tmp_path.iterdir()) == sorted(paths)
    assert_compacted(paths, written)


def test_a_file_rerun_cannot_read_leaves_the_others_compacted_and_is_named(tmp_path, capsys):
    """A folder's one process fails on a file of random bytes: the files then go one at a
    time, each good one compacted, the bad one as it was and named in a warning."""
    paths = [tmp_path / f"run{k}.rrd" for k in range(3)]
    written = uncompacted(paths)
    bad = tmp_path / "bad.rrd"
    noise = np.random.default_rng(0).bytes(4096)
    bad.write_bytes(noise)
    compact(paths[0], bad, *paths[1:])
    assert_compacted(paths, written)
    assert bad.read_bytes() == noise
    said = capsys.readouterr().err.strip().splitlines()
    assert len(said) == 1 and said[0].startswith(f"warning: {bad} was not compacted: ")


def test_a_compaction_cut_short_by_a_kill_adds_no_recording_to_a_report(tmp_path):
    """A kill during `compact` leaves its scratch folder of links: a report of the directory
    reads each run once, and the next compaction there removes it once it is stale."""
    paths = [tmp_path / "a.rrd", tmp_path / "b.rrd"]
    written = uncompacted(paths)
    stale, fresh = (tmp_path / f"{SCRATCH_PREFIX}{name}" for name in ("old", "new"))
    for scratch in (stale, fresh):
        (scratch / "given").mkdir(parents=True)
        os.link(paths[0], scratch / "given" / "0.rrd")
    assert find_recordings((str(tmp_path),)) == paths
    hours_ago = time.time() - STALE_SECONDS - 60
    os.utime(stale, (hours_ago, hours_ago))
    compact(*paths)
    assert_compacted(paths, written)
    assert not stale.exists() and fresh.is_dir()


def test_runs_that_are_not_replicates_are_not_averaged_and_differences_are_named(tmp_path):
    """Two recordings of one bandit, params and preset, with other skills: two rows, each
    saying which skills; a recording of a bandit the lab does not know: skipped, one line."""
    for skills_source, seed in (("oracle", 0), ("shipped", 1)):
        recording = RunRecording(
            tmp_path / f"{skills_source}.rrd",
            {**config("ucb-a1", seed), "skill_source": {"source": skills_source}},
        )
        recording.at(0)
        recording.iteration(np.array([0.5, 0.5]), 0.1 + seed, 0.1 + seed, 0.0, np.array([0.5] * 2))
        recording.close()
    stranger = RunRecording(tmp_path / "stranger.rrd", {**config("ucb-a1", 2), "bandit": "nope"})
    stranger.at(0)
    stranger.iteration(np.array([0.5, 0.5]), 0.0, 0.0, 0.0, np.array([0.5, 0.5]))
    stranger.close()
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
        main(ReportSettings(paths=(str(tmp_path),), out=str(tmp_path / "out")))
    assert stderr.getvalue() == (
        f"skipped {tmp_path / 'stranger.rrd'}: unknown bandit 'nope' in its /config\n"
    )
    rows = table((tmp_path / "out" / "report.md").read_text())
    assert list(rows) == [("ucb", "alpha=1 · skills=oracle"), ("ucb", "alpha=1 · skills=shipped")]
    assert [row[5] for row in rows.values()] == ["0.1000 ± 0.0000", "1.1000 ± 0.0000"]


def test_runs_of_another_composition_rule_or_policy_tau_are_other_rows(tmp_path):
    """The rule (a recording without one was composed by Eq. 9) and the Boltzmann policy's tau
    make runs non-replicates, and their rows say so."""
    configs = [
        {},
        {"compose": "eq9"},
        {"compose": "max-weighted"},
        {"policy": "boltzmann", "policy_tau": 0.1},
        {"policy": "boltzmann", "policy_tau": 0.2},
    ]
    for i, extra in enumerate(configs):
        recording = RunRecording(tmp_path / f"run-{i}.rrd", {**config("ucb-a1", i), **extra})
        recording.at(0)
        recording.iteration(np.array([0.5, 0.5]), 0.1, 0.1, 0.0, np.array([0.5] * 2))
        recording.close()
    with contextlib.redirect_stdout(io.StringIO()):
        main(ReportSettings(paths=(str(tmp_path),), out=str(tmp_path / "out")))
    rows = table((tmp_path / "out" / "report.md").read_text())
    assert len(rows) == 4  # the first two are replicates: both Eq. 9
    labels = " ".join(label for _, label in rows)
    assert "compose=max-weighted" in labels and "policy_tau=0.2" in labels
    assert [row[3] for row in rows.values()].count("2 (0, 1)") == 1
