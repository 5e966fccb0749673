"""`lab study`: the map's numbers against the truth computed directly, the same map on any number
of workers, what the oracle's physics says, and the command's files read back (the recording
with rerun's own reader, the figures as images)."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.image import imread
from rerun.chunk import RrdReader

import lab.commands.study as study_command
from lab.loop.preferences import Preference
from lab.loop.sources import load_source
from lab.loop.study import DVS, MAX_WRONG, MIN_GAP, TAUS, Cell, StudyGrid, shifts, study_map
from lab.loop.truth import Play, Truth

SMALL = StudyGrid(
    taus=(0.05, 0.3), dvs=(0.0, 0.25, 1.0), layouts=120, weight_step=0.1, shift_step=0.25, dqn=False
)


@pytest.fixture(scope="module")
def small_map() -> list[Cell]:
    return study_map(SMALL)


def test_every_cell_is_the_truth_computed_directly(small_map):
    assert len(small_map) == 2 * 3 * 2 * 2
    for cell in small_map[::5]:
        source = load_source("oracle", tau=cell.tau)
        truth = Truth(source, SMALL.layouts, play=Play(policy=cell.policy, rule=cell.rule))
        preference = Preference(f"unequal:dv={cell.dv!r}", 0)
        values, cost = preference.values(), preference.step_cost
        weights = SMALL.weights(cell.rule, cell.tau)
        mu = [truth.mean_return(w, values, cost) for w in weights]
        half = [tuple(w) for w in weights].index((0.5, 0.5))
        assert cell.best == pytest.approx(max(mu), abs=1e-12)
        assert cell.mu_half == pytest.approx(truth.mean_return(0.5, values, cost), abs=1e-12)
        assert cell.mu_edges == pytest.approx((mu[0], mu[-1]), abs=1e-12)
        assert cell.gap_half == pytest.approx(max(mu) - mu[half], abs=1e-12)
        assert cell.low <= cell.w_star <= cell.high


def test_eq9_adds_the_weights_of_small_shifts_near_the_edges():
    linear = SMALL.weights("max-weighted", 0.05)
    assert linear[:, 0].tolist() == pytest.approx(np.linspace(0, 1, 11).tolist())
    eq9 = SMALL.weights("eq9", 0.05)
    inner = 0.05 * np.log(eq9[1:-1, 0] / eq9[1:-1, 1])
    for s in (0.25, 0.5, 0.75, 1.0, -1.0):
        assert np.isclose(inner, s).any()
    # At tau 0.01 a shift of 1 is a weight of 1 - 4e-44 on the other skill: kept, not rounded.
    tiny = SMALL.weights("eq9", 0.01)
    assert 0 < tiny[1, 0] < 1e-40 and tiny[-2, 1] == tiny[1, 0]
    assert np.allclose(tiny.sum(axis=1), 1.0) and (np.diff(shifts(tiny, 0.01)) > 0).all()


def test_the_map_is_the_same_on_two_workers(small_map):
    assert study_map(SMALL, workers=2) == small_map


def test_softer_skills_pick_up_more_wrong_objects(small_map):
    wrong = {(c.tau, c.policy): c.wrong for c in small_map}
    for policy in ("greedy", "boltzmann"):
        assert wrong[0.05, policy] < 0.01 < 0.1 < wrong[0.3, policy]
    # The skills alone do not depend on the composition rule.
    assert len({(c.tau, c.policy, c.wrong) for c in small_map}) == 4


def test_a_real_question_needs_both_gaps_and_few_wrong_pickups():
    def cell(best, half, edges, wrong):
        return Cell(
            "oracle", 0.1, 0.0, "greedy", "eq9", best, 0.5, 0.4, 0.6, 0.0, half, edges, wrong, 0
        )

    assert cell(0.5, 0.5 - MIN_GAP, (0.4, 0.5 - MIN_GAP), MAX_WRONG).question
    assert not cell(0.5, 0.49, (0.4, 0.4), 0.0).question  # w = 0.5 does nearly as well
    assert not cell(0.5, 0.4, (0.4, 0.49), 0.0).question  # a single skill does nearly as well
    assert not cell(0.5, 0.4, (0.4, 0.4), MAX_WRONG + 0.01).question  # the skills misbehave


def test_bad_grids_are_refused_with_the_value():
    for change, words in (
        ({"taus": (0.0,)}, "tau"),
        ({"dvs": (2.5,)}, "dv"),
        ({"dvs": ()}, "dvs"),
        ({"weight_step": 0.3}, "0.3"),
        ({"policies": ("softmax",)}, "softmax"),
        ({"rules": ("sum",)}, "sum"),
        ({"layouts": 1}, "1"),
    ):
        with pytest.raises(ValueError, match=words):
            StudyGrid(**change)


def test_the_command_line_defaults_are_the_studys():
    assert study_command.TAUS == TAUS and study_command.DVS == DVS


def lab(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "lab", *args], capture_output=True, text=True, cwd=cwd
    )


@pytest.mark.slow
def test_lab_study_writes_figures_tables_and_a_recording(tmp_path):
    out = tmp_path / "study"
    args = ["study", "--taus", "0.05", "0.3", "--dvs", "0", "0.5", "--layouts", "60"]
    done = lab(*args, "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "pair" in done.stderr  # progress
    for name in study_command.FILES:
        assert (out / name).stat().st_size > 0
    for png in ("map.png", "dqn.png"):
        assert imread(out / png).shape[0] > 300
    # The DQN skills come in at the shipped tau the grid holds (0.05), not at 0.3.
    rows = (out / "map.csv").read_text().splitlines()
    assert len(rows) == 1 + (2 + 1) * 2 * 2 * 2
    assert sum(row.startswith("dqn,0.05,") for row in rows) == 8
    table = (out / "map.md").read_text()
    assert "lab study --taus 0.05 0.3 --dvs 0.0 0.5 --layouts 60" in table
    assert table.count("| oracle |") == 4 + 16
    chunks = {
        str(c.entity_path): c.to_record_batch() for c in RrdReader(str(out / "map.rrd")).stream()
    }
    assert {"/figures/map", "/figures/dqn", "/table"} <= chunks.keys()
    assert "/map/oracle/greedy/eq9/w_star" in chunks and "/map/dqn/boltzmann/eq9/gap_edge" in chunks
    text = chunks["/table"].column("TextDocument:text")[-1].as_py()[0]
    assert "lab study --taus 0.05 0.3" in text and "| oracle | greedy | eq9 |" in text
    again = lab(*args, "--out", str(out))
    assert again.returncode == 2 and "--force" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "args, words",
    [
        (["--taus", "0"], "tau"),
        (["--taus", "abc"], "invalid float value: 'abc'"),
        (["--dvs", "-1"], "dv"),
        (["--weight-step", "0.3"], "weight step"),
        (["--layouts", "1"], "--layouts"),
        (["--workers", "0"], "--workers"),
        (["--shift-step", "0"], "shift step"),
        (["--out", "/etc/hostname"], "is a file"),
    ],
)
def test_a_lab_study_mistake_is_one_line(tmp_path, args, words):
    out = [] if "--out" in args else ["--out", str(tmp_path / "never")]
    done = lab("study", *args, *out)
    assert done.returncode == 2
    assert words in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "never").exists()


def test_the_map_csv_holds_every_number_of_a_cell(small_map):
    from lab.report.study import COLUMNS

    row = small_map[0].to_dict()
    assert set(COLUMNS) <= set(row)
    assert json.loads(json.dumps(row))["question"] is small_map[0].question
    assert all(math.isfinite(row[k]) for k in ("best", "gap_half", "gap_edge", "wrong"))
