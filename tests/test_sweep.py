"""`lab sweep`: a small sweep end to end with its report, resume after SIGKILL, the Ray executor.

The small sweep is 2 algorithms (HOO on the paper preset, LinUCB on the contextual one) x 2
Table 1 settings x 2 seeds x 50 iterations, with the oracle's skills.
"""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import STOPPED

from lab.cli import main
from lab.commands.sweep import SweepSettings
from lab.loop.paper import TABLE_1, table_1_specs
from lab.loop.sweep import RUN_COST, parts, saved_runs
from lab.record.reader import read_run, recording_id

SMALL = [
    "--algorithms", "hoo", "linucb", "--settings", "2", "--seeds", "0", "43",
    "--iterations", "50", "--skills", "oracle", "--truth-layouts", "100", "--max-steps", "200",
    "--checkpoint-every", "10", "--frames-every", "25", "--no-progress",
]  # fmt: skip


def sweep(out, *extra):
    main(["sweep", *SMALL, "--out", str(out), *extra])
    return json.loads((out / "results.json").read_text())


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "small"
    return out, sweep(out)


def test_a_sweep_runs_every_setting_and_seed_of_table_1(small):
    out, results = small
    names = {(r["bandit"], json.dumps(r["params"]), r["seed"]) for r in results["runs"]}
    expected = {
        (bandit, json.dumps(params), seed)
        for bandit in ("hoo", "linucb")
        for params in TABLE_1[bandit][:2]
        for seed in (0, 43)
    }
    assert names == expected
    assert {r["preset"] for r in results["runs"] if r["bandit"] == "linucb"} == {"paper-contextual"}
    assert all(r["iterations"] == 50 for r in results["runs"])
    assert len(list((out / "runs").glob("*.rrd"))) == 8
    table = (out / "results.md").read_text()
    assert table.count("| paper | hoo |") == 2 and table.count("| paper-contextual | linucb |") == 2


def test_the_results_are_what_the_recordings_hold(small):
    out, results = small
    for result in results["runs"]:
        run = read_run(out / "runs" / f"{result['name']}.rrd")
        assert list(run.iteration) == list(range(50))
        assert run.mean_reward[-1] == pytest.approx(result["mean_reward"], abs=1e-12)
        assert run.regret[-1] == pytest.approx(result["regret"], abs=1e-12)
        assert run.config["sweep"]["algorithms"] == ["hoo", "linucb"]


def test_the_report_of_a_sweep_draws_the_papers_figures(small, tmp_path):
    out, _ = small
    main(["report", str(out), "--out", str(tmp_path)])
    for figure in ("bandits.png", "mean_reward.png", "arms.png", "estimates.png", "regret.png"):
        assert (tmp_path / figure).stat().st_size > 10_000, figure
    report = (tmp_path / "report.md").read_text()
    assert "8 runs in 4 settings" in report
    assert "(bandits.png)" in report and "(estimates.png)" in report
    assert (
        report.count("| paper | hoo |") == 2 and report.count("| paper-contextual | linucb |") == 2
    )


def test_the_sweep_and_the_report_of_its_recordings_write_one_table(small, tmp_path):
    out, _ = small
    main(["report", str(out), "--out", str(tmp_path)])

    def table(text: str) -> list[str]:
        return [line for line in text.splitlines() if line.startswith(("| ", "- "))]

    from_runs = table((out / "results.md").read_text())
    rows = [line for line in from_runs if line.startswith("| ") or "mean reward" in line]
    assert len(rows) == 1 + 4 + 2  # the header, 4 settings, the best setting of each bandit
    # Then the paired comparisons, and HOO's two settings, which chose alike on both seeds.
    assert "- hoo (rho=0.6, v1=0.4), hoo (rho=0.8, v1=0.2) (paper, 2 seeds)" in from_runs
    assert from_runs == table((tmp_path / "report.md").read_text())


RESUMES = [
    pytest.param(signal.SIGKILL, ["--workers", "1"], [], id="sigkill"),
    pytest.param(signal.SIGINT, ["--workers", "1"], [], id="ctrl-c"),
    pytest.param(signal.SIGKILL, ["--workers", "2"], [], id="sigkill-2-workers"),
    pytest.param(signal.SIGINT, ["--workers", "2"], [], id="ctrl-c-2-workers"),
    pytest.param(signal.SIGKILL, ["--workers", "2"], ["--workers", "1"], id="sigkill-2-then-1"),
    pytest.param(signal.SIGKILL, ["--workers", "1"], ["--workers", "3"], id="sigkill-1-then-3"),
    pytest.param(signal.SIGKILL, ["--workers", "2"], ["--executor", "ray"], id="sigkill-then-ray"),
]


def checkpointed(out):
    """Each run's latest checkpointed iteration."""
    return {name: t for name, (t, _) in saved_runs(out / "checkpoints").items()}


@pytest.mark.slow
@pytest.mark.parametrize(("stop", "start_with", "resume_with"), RESUMES)
def test_a_stopped_sweep_resumes_to_the_same_results(
    small, tmp_path, stop, start_with, resume_with
):
    """Stopped (killed, or Ctrl-C) mid-way, the same command, or the same sweep with other
    workers or under the other executor, ends with the results of a sweep never stopped."""
    if "ray" in resume_with:
        pytest.importorskip("ray")
    _, uninterrupted = small
    out = tmp_path / "stopped"
    command = [sys.executable, "-m", "lab", "sweep", *SMALL, "--out", str(out), *start_with]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while len(checkpointed(out)) < 8 and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)  # every run checkpointed (each worker's group)
    process.send_signal(stop)
    stdout, stderr = process.communicate(timeout=60)
    if stop == signal.SIGKILL:
        assert process.returncode == -signal.SIGKILL, stderr
    else:
        assert process.returncode in STOPPED, stderr  # stopped, not finished: not 0
        assert "the same command resumes from the last checkpoint" in stdout
        assert "Traceback" not in stderr, stderr
    stopped_at = checkpointed(out)
    assert len(stopped_at) == 8 and min(stopped_at.values()) < 50, stopped_at  # mid-way
    ids = {path.name: recording_id(path) for path in (out / "runs").glob("*.rrd")}
    assert sweep(out, *resume_with) == uninterrupted
    run = read_run(next((out / "runs").glob("hoo-*.rrd")))
    assert list(run.iteration) == list(range(50))  # the rewritten recording has no repeats
    # Each resumed recording is still the recording it was: one id, its run's name first.
    assert ids and {name: recording_id(out / "runs" / name) for name in ids} == ids
    assert all(rid.startswith(name.removesuffix(".rrd") + "-") for name, rid in ids.items())


@pytest.mark.parametrize("workers", ["1", "3"])
def test_every_number_of_workers_gives_the_same_results_and_recordings(small, tmp_path, workers):
    """One process, or the runs split over worker processes: the same results, and every
    recording holds the same rewards, regrets and weights."""
    out, results = small
    assert sweep(tmp_path / "other", "--workers", workers) == results
    for result in results["runs"]:
        name = f"{result['name']}.rrd"
        mine, theirs = read_run(out / "runs" / name), read_run(tmp_path / "other" / "runs" / name)
        for column in ("reward", "mean_reward", "regret", "estimate", "mean_weight"):
            same = np.array_equal(getattr(mine, column), getattr(theirs, column), equal_nan=True)
            assert same, (name, column)


def test_the_workers_end_with_a_driver_killed_by_sigkill(tmp_path):
    out = tmp_path / "orphans"
    command = [sys.executable, "-m", "lab", "sweep", *SMALL, "--out", str(out), "--workers", "2"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    children = Path(f"/proc/{process.pid}/task/{process.pid}/children")
    deadline = time.monotonic() + 120
    while not checkpointed(out) and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    workers = [int(pid) for pid in children.read_text().split()]
    assert len(workers) >= 2, workers  # the two workers (and multiprocessing's tracker)
    process.kill()
    process.wait(timeout=30)
    deadline = time.monotonic() + 10
    while any(Path(f"/proc/{pid}").exists() for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    alive = [pid for pid in workers if Path(f"/proc/{pid}").exists()]
    assert not alive, f"left running after the driver's death: {alive}"


def test_the_ray_executor_gives_the_same_results(small, tmp_path):
    pytest.importorskip("ray")
    _, local = small
    assert sweep(tmp_path / "ray", "--executor", "ray") == local


def test_without_ray_the_ray_executor_says_how_to_install_it_and_writes_nothing(tmp_path):
    out = tmp_path / "no-ray"
    code = (
        "import sys; sys.modules['ray'] = None  # as if Ray were not installed\n"
        "from lab.cli import main\n"
        f"main(['sweep', *{SMALL!r}, '--out', {str(out)!r}, '--executor', 'ray'])"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert "--executor ray needs Ray" in result.stderr and "'.[ray]'" in result.stderr
    assert not out.exists()  # nothing left that would refuse the retry with --executor local


def test_a_sweep_refuses_a_directory_of_another_sweep(small, capsys):
    out, _ = small
    with pytest.raises(SystemExit) as stop:
        main(["sweep", *SMALL, "--out", str(out), "--iterations", "60"])
    assert stop.value.code == 2
    assert "holds a sweep with other settings (iterations)" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"algorithms": ("ucb", "greedy")}, "--algorithms must name some of ucb, softmax"),
        ({"seeds": (0, 0)}, "--seeds must be distinct"),
        ({"settings": 6}, "--settings must be a whole number in 1..5, got 6"),
        ({"address": "10.0.0.1:6379"}, "needs --executor ray"),
    ],
)
def test_bad_settings_are_refused_with_the_value(settings, message):
    with pytest.raises(ValueError, match=message):
        SweepSettings(**settings)


def test_the_grid_is_table_1():
    assert [p["alpha"] for p in TABLE_1["ucb"]] == pytest.approx([0, 1, 2**0.5, 3**0.5, 2])
    assert [(p["v1"], p["rho"]) for p in TABLE_1["hoo"]] == [
        (0.2, 0.8), (0.4, 0.6), (0.5, 0.5), (0.7, 0.4), (0.9, 0.3),
    ]  # fmt: skip
    assert [p["R"] for p in TABLE_1["lints"]] == pytest.approx([0, 0.01, 0.5, 1, 2**0.5])
    assert all(len(settings) == 5 for settings in TABLE_1.values())
    assert np.allclose([p["tau"] for p in TABLE_1["softmax"]], [0.1, 0.2, 0.3, 0.4, 0.5])


def test_a_finished_sweep_run_again_rewrites_no_recording(small):
    out, results = small
    recordings = sorted((out / "runs").glob("*.rrd"))
    before = {path: path.stat().st_mtime_ns for path in recordings}
    assert sweep(out) == results
    assert {path: path.stat().st_mtime_ns for path in recordings} == before


def test_a_second_sweep_into_one_directory_is_refused(tmp_path):
    out = tmp_path / "one"
    command = [sys.executable, "-m", "lab", "sweep", *SMALL, "--out", str(out)]
    first = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert first.stdout.readline().startswith("sweep of 8 runs")  # it holds the directory
        second = subprocess.run(command, capture_output=True, text=True, timeout=120)
        assert second.returncode == 2 and second.stderr.count("\n") == 1, second.stderr
        assert f"being written by another process (pid {first.pid})" in second.stderr
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait(timeout=30)


def test_a_sweep_plays_any_preset_with_the_bandits_that_can():
    from lab.loop.paper import table_1_specs

    free = table_1_specs(tuple(TABLE_1), 1, (0,), "unequal:dv=0.25")
    assert [s.bandit for s in free] == ["ucb", "softmax", "exp3", "thompson", "zooming", "hoo"]
    assert {s.preset for s in free} == {"unequal:dv=0.25"}
    contextual = table_1_specs(tuple(TABLE_1), 1, (0,), "contextual-positive:d=5")
    assert [s.bandit for s in contextual] == ["linucb", "lints"]
    paper = table_1_specs(("ucb", "linucb"), 1, (0,))
    assert [s.preset for s in paper] == ["paper", "paper-contextual"]


def test_a_sweeps_preset_is_canonical_and_names_its_directory():
    settings = SweepSettings(preset="unequal:dv=0.250", skills="oracle")
    assert settings.preset == "unequal:dv=0.25"
    assert settings.algorithms == ("ucb", "softmax", "exp3", "thompson", "zooming", "hoo")
    assert settings.directory.name == "sweep-unequal-dv-0.25-oracle"
    for preset, words in (
        ("unequal:dv=3", "dv must be in"),
        ("nonsense", "nonsense"),
    ):
        with pytest.raises(ValueError, match=words):
            SweepSettings(preset=preset)
    with pytest.raises(ValueError, match="contextual, and none of --algorithms ucb hoo"):
        SweepSettings(preset="contextual-positive", algorithms=("ucb", "hoo"))


@pytest.mark.parametrize("k", [2, 3, 8, 200])
def test_the_local_parts_hold_every_run_once_and_keep_each_bandits_runs_together(k):
    specs = table_1_specs(tuple(TABLE_1), 5, (0, 43, 51, 79, 101))
    found = parts(specs, k)
    assert len(found) == k
    assert sorted(s.name for part in found for s in part) == sorted(s.name for s in specs)
    if k <= 8:  # as many algorithms as parts or more: each algorithm's runs in one part
        homes = {
            bandit: {i for i, part in enumerate(found) for s in part if s.bandit == bandit}
            for bandit in TABLE_1
        }
        assert all(len(home) == 1 for home in homes.values()), homes
    costs = [sum(RUN_COST.get(s.bandit, 1.0) for s in part) for part in found]
    assert max(costs) - min(costs) <= 25 * max(RUN_COST.values()), costs  # within a piece
