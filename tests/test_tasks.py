"""Composing any two or more of the six skills: Eq. 9, the truth over the simplex, every bandit
on it, the run loop's recordings and the command line's checks (`--tasks`)."""

import subprocess
import sys

import numpy as np
import pytest
from rerun.chunk import RrdReader

import bandits
from lab.commands import agent
from lab.env.game import OBJECTS, random_layouts, task_rewards
from lab.loop import sources
from lab.loop.preferences import Preference
from lab.loop.runs import Runs
from lab.loop.sources import load_source
from lab.loop.specs import RunSpec
from lab.loop.truth import Truth
from lab.oracle.exact import soft_value_iteration
from skills import compose

THREE = ("purple_circle", "beige_square", "blue_circle")
PAPER = Preference("paper", 0)


@pytest.fixture(scope="module")
def truth3() -> Truth:
    return Truth(load_source("oracle", 0.2, THREE), n_layouts=300)


def test_three_oracle_skills_compose_to_the_composed_task_by_eq9():
    source = load_source("oracle", 0.3, THREE)
    layouts = random_layouts(np.random.default_rng(5), 6)
    weights = np.array([0.5, 0.3, 0.2])
    rewards = np.stack([task_rewards(name) for name in THREE])
    # Eq. 8 written out: each object's composed terminal reward.
    r_w = 0.3 * np.log((weights[:, None] * np.exp(rewards / 0.3)).sum(axis=0))
    composed_task = soft_value_iteration(layouts, r_w, 0.3).q
    got = compose(source.maps(layouts), weights, 0.3)
    np.testing.assert_allclose(got, composed_task, rtol=0, atol=1e-9)


def test_a_third_skill_of_weight_zero_leaves_the_truth_of_two(truth3):
    two = Truth(load_source("oracle", 0.2, THREE[:2]), n_layouts=300)
    for w in (0.0, 0.3, 0.5, 0.8, 1.0):
        assert truth3.mean_return([w, 1 - w, 0.0], PAPER.values(), 0.1) == pytest.approx(
            two.mean_return(w, PAPER.values(), 0.1), abs=1e-12
        )


def test_the_truth_of_three_skills_is_tabulated_on_the_simplex_grid(truth3):
    assert truth3.weights.shape == (66, 3)
    np.testing.assert_allclose(truth3.weights.sum(axis=1), 1.0)
    mu = truth3.curve(PAPER.values(), 0.1)
    best = truth3.best(PAPER.values(), 0.1)
    assert best.mean_reward == pytest.approx(mu.max())
    assert truth3.weights[mu.argmax()].tolist() in [list(w) for w in best.tied]
    # The blue circle is worth -1 under the paper preset: no weight tied for best gives it any.
    assert all(w[2] == 0 for w in best.tied) and best.centre[2] == 0
    assert sum(best.centre) == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize(
    ("weights", "message"),
    [
        ([0.5, 0.5], "are not 3 numbers"),
        ([0.5, 0.7, -0.2], "are not 3 numbers >= 0"),
        ([0.5, float("nan"), 0.5], r"\[0.5, nan, 0.5\]"),
        ([0.2, 0.2, 0.2], "summing to 1"),
        (0.5, "one per skill"),
    ],
)
def test_bad_simplex_weights_are_refused_with_their_value(truth3, weights, message):
    with pytest.raises(ValueError, match=message):
        truth3.mean_return(weights, PAPER.values(), 0.1)


@pytest.mark.parametrize("name", bandits.NAMES)
def test_every_bandit_plays_three_skills_on_the_simplex(truth3, name):
    preset = "paper-contextual:d=5" if name in bandits.CONTEXTUAL else "paper"
    runs = Runs([RunSpec(name, seed=1, preset=preset)], truth3_source(), truth3, max_steps=100)
    for _ in range(4):
        runs.step_all()
        w = runs.last_weights[:, 0]
        assert w.shape == (3,) and (w >= 0).all() and w.sum() == pytest.approx(1.0)
    assert runs.bandits[0].n_skills == 3 and np.isfinite(runs.regret).all()


def truth3_source():
    return load_source("oracle", 0.2, THREE)


def test_a_run_of_three_skills_records_a_weight_and_a_value_map_per_skill(truth3, tmp_path):
    path = tmp_path / "three.rrd"
    runs = Runs([RunSpec("ucb", seed=0)], truth3_source(), truth3, 100, record_to=lambda s: path)
    for _ in range(3):
        runs.step_all()
    runs.close()
    entities = {c.entity_path for c in RrdReader(path).stream()}
    for name in THREE:
        assert {f"/bandit/weight/{name}", f"/q/{name}", f"/oracle/best_weight/{name}"} <= entities
    assert "/oracle/best_weight/midpoint" not in entities
    oracle = runs.configs[0]["oracle"]
    assert len(oracle["weights"]) == 66 and len(oracle["mu"]) == 66 and "w" not in oracle


def test_the_default_tasks_are_the_sources_and_every_object_is_a_task():
    assert agent.TASKS == sources.SKILLS
    assert agent.SkillSettings(tasks=",".join(OBJECTS)).task_names() == OBJECTS


@pytest.mark.parametrize(
    ("tasks", "message"),
    [
        ("purple_circle", "two or more distinct skills"),
        ("purple_circle,purple_circle", "two or more distinct skills"),
        ("purple_circle,red_circle", "unknown red_circle"),
    ],
)
def test_a_wrong_task_list_is_one_line_and_exit_2(tmp_path, tasks, message):
    command = [sys.executable, "-m", "lab", "run", "--tasks", tasks, "--iterations", "1"]
    done = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert done.returncode == 2
    assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert "Traceback" not in done.stderr
