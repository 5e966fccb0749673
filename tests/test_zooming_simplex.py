"""Zooming over more than two skills: arms are points u of the box [0, 1]^(n_skills - 1), weights
``stick_breaking(u)``, activation on a grid of candidates (``bandits/zooming.py``); two skills
keep the exact interval rule (one behaviour per test)."""

import json
import math
import re

import numpy as np
import pytest

import bandits
from bandits._core import stick_breaking
from bandits.zooming import MAX_CANDIDATES, grid_side

PEAK = np.array([0.5, 0.3, 0.2])


def peak_reward(w: np.ndarray, peak: np.ndarray, rng: np.random.Generator) -> float:
    return float(1.0 - np.abs(w - peak).sum() + 0.1 * rng.standard_normal())


def golden_reward(w: np.ndarray, t: int) -> float:
    return round(1.0 - float(np.abs(w - PEAK).sum()) + 0.3 * math.sin(7.0 * t + 3.0 * w[1]), 12)


def play(b: bandits.Bandit, rounds: int, seed: int = 0) -> list[list[float]]:
    """Play ``rounds`` rounds of ``peak_reward`` (peak ``PEAK`` for three skills, else the
    uniform weights); return the chosen weight vectors."""
    rng = np.random.default_rng(seed)
    peak = PEAK if b.n_skills == 3 else np.full(b.n_skills, 1.0 / b.n_skills)
    chosen = []
    for _ in range(rounds):
        w = b.select()
        chosen.append(w.tolist())
        b.update(w, peak_reward(w, peak, rng))
    return chosen


@pytest.mark.parametrize("n_skills", [3, 4])
def test_selections_are_weight_vectors_on_the_simplex(n_skills):
    b = bandits.make("zooming", seed=0, n_skills=n_skills, alpha=0.05)
    chosen = np.array(play(b, 300))
    assert chosen.shape == (300, n_skills)
    assert np.all(chosen >= 0)
    assert chosen.sum(axis=1) == pytest.approx(np.ones(300), abs=1e-12)
    assert len(b.info()["counts"]) > 5  # several arms were activated, not only the first


def test_make_builds_zooming_for_three_skills():
    b = bandits.make("zooming", seed=0, n_skills=3)
    assert isinstance(b, bandits.Zooming)
    assert b.params["n_skills"] == 3
    assert b.select().shape == (3,)


# Weights chosen in 20 rounds with seed 7, alpha 0.05, horizon 1000, recorded from this
# implementation: they pin the grid, the activation rule and its use of the generator. The box's
# centre (0.5, 0.25, 0.25) comes first; once r < 0.5, uncovered candidates farthest from the
# active arms (at first on the box's faces, 0.5 from the centre), ties broken by seeded draws.
GOLDEN_3 = [
    [0.5, 0.25, 0.25],
    [0.9964539007, 0.0027790353, 0.000767064],
    [0.3723404255, 0.6254338313, 0.0022257432],
    [0.719858156, 0.0009934108, 0.2791484332],
    [0.1524822695, 0.003005382, 0.8445123485],
    [0.0035460993, 0.4982269504, 0.4982269504],
    [0.5, 0.25, 0.25],
    [0.5, 0.25, 0.25],
    [0.719858156, 0.0009934108, 0.2791484332],
    [0.9397163121, 0.0220185101, 0.0382651778],
] + [[0.5, 0.25, 0.25]] * 10


def test_golden_decisions_for_three_skills():
    b = bandits.make("zooming", seed=7, n_skills=3, alpha=0.05, horizon=1000)
    chosen = []
    for t in range(20):
        w = b.select()
        chosen.append(w.tolist())
        b.update(w, golden_reward(w, t))
    assert np.array(chosen) == pytest.approx(np.array(GOLDEN_3), abs=1e-9)


def test_two_skills_keep_their_golden_decisions():
    # GOLDEN["zooming"] and golden_reward of tests/test_bandits_algorithms.py, copied.
    golden = [0.5] * 11 + [0.9903378144, 0.9903378144, 0.0096621856, 0.0096621856, 0.9903378144]
    b = bandits.make("zooming", seed=7)
    chosen = []
    for t in range(16):
        w = b.select()
        chosen.append(float(w[0]))
        b.update(w, round(0.9 - abs(w[0] - 0.6) + 0.3 * math.sin(7.0 * t + 3.0 * w[0]), 12))
    assert chosen == pytest.approx(golden, abs=1e-9)


def test_two_skills_activate_the_midpoint_of_the_first_gap_by_hand():
    # As test_zooming_activation_and_radii_by_hand: round 19 activates (0.5 - r) / 2 exactly.
    b = bandits.make("zooming", seed=0, alpha=1.0, horizon=100, ties="first")
    for _ in range(18):
        b.update(b.select(), 0.7)
    r = math.sqrt(math.log(100) / 19)
    assert b.select()[0] == pytest.approx((0.5 - r) / 2, rel=1e-12)


def test_the_first_arm_is_the_centre_of_the_box():
    for n_skills in (3, 4, 6):
        b = bandits.make("zooming", seed=0, n_skills=n_skills)
        assert b.select().tolist() == stick_breaking([0.5] * (n_skills - 1)).tolist()


@pytest.mark.parametrize(("ties", "steps"), [("first", 0), ("last", 140)])
def test_an_uncovered_box_activates_the_farthest_candidate_by_hand(ties, steps):
    # n_skills=3: 141 x 141 candidates (s + 0.5) / 141. After one play of the centre (step 70),
    # r = sqrt(0.05 ln 1000 / 2) = 0.416 < 0.5 covers floor(0.416 * 141) = 58 steps of it:
    # the candidates 70 steps away (the box's faces) are the farthest, tied; "first" takes the
    # lowest index, steps (0, 0), "last" the highest, (140, 140).
    b = bandits.make("zooming", seed=0, n_skills=3, alpha=0.05, horizon=1000, ties=ties)
    b.update(b.select(), 0.5)
    assert math.floor(math.sqrt(0.05 * math.log(1000) / 2) * 141) == 58
    u = (steps + 0.5) / 141
    assert b.select().tolist() == pytest.approx(stick_breaking([u, u]).tolist(), abs=1e-15)
    assert b.info()["points"][-1].tolist() == [u, u]


def test_arms_stay_farther_apart_than_min_radius():
    b = bandits.make("zooming", seed=0, n_skills=3, alpha=0.0, min_radius=0.2)
    sizes = []
    for _ in range(80):
        w = b.select()
        b.update(w, w[0])
        sizes.append(len(b.info()["counts"]))
    points = b.info()["points"]
    apart = np.abs(points[:, None, :] - points[None, :, :]).max(axis=2)
    assert np.min(apart[~np.eye(len(points), dtype=bool)]) > 0.2
    assert sizes[40] == sizes[-1]  # every candidate is covered: activations stopped


def test_grid_sides_keep_the_candidates_bounded():
    sides = {d: grid_side(d) for d in range(2, 10)}
    assert sides == {2: 141, 3: 27, 4: 11, 5: 7, 6: 5, 7: 3, 8: 3, 9: 3}
    assert all(side % 2 == 1 and side**d <= MAX_CANDIDATES for d, side in sides.items())
    assert all((side + 2) ** d > MAX_CANDIDATES for d, side in sides.items())


def test_info_gives_box_points_of_every_arm():
    b = bandits.make("zooming", seed=0, n_skills=4, alpha=0.05)
    play(b, 100)
    info = b.info()
    m = len(info["counts"])
    assert set(info) == {"points", "counts", "means", "radii"}
    assert info["points"].shape == (m, 3)
    assert info["means"].shape == info["radii"].shape == (m,)
    assert info["counts"].sum() == 100
    assert np.all((info["points"] > 0) & (info["points"] < 1))


def test_best_weight_is_the_most_played_arms_weight_vector():
    b = bandits.make("zooming", seed=0, n_skills=3, alpha=0.05)
    assert b.best_weight().tolist() == [0.5, 0.25, 0.25]  # before any arm: the centre
    play(b, 200)
    info = b.info()
    best = b.best_weight()
    assert best.shape == (3,)
    assert best.tolist() == stick_breaking(info["points"][np.argmax(info["counts"])]).tolist()


@pytest.mark.parametrize("n_skills", [3, 5])
def test_state_round_trip_mid_run_gives_identical_next_choices(n_skills):
    b = bandits.make("zooming", seed=3, n_skills=n_skills, alpha=0.05)
    play(b, 150, seed=1)
    resumed = bandits.from_state_dict(json.loads(json.dumps(b.state_dict(), allow_nan=False)))
    assert play(resumed, 100, seed=2) == play(b, 100, seed=2)
    assert resumed.info()["points"].tolist() == b.info()["points"].tolist()


def test_state_with_a_cell_outside_the_grid_is_named():
    b = bandits.make("zooming", seed=0, n_skills=3)
    play(b, 5)
    state = b.state_dict()
    state["state"]["cells"][0] = 141**2
    message = "zooming state 'cells' must be candidate indices 0 to 19880; got [19881]"
    with pytest.raises(ValueError, match=re.escape(message)):
        bandits.from_state_dict(state)


def test_more_than_ten_skills_is_a_value_error_naming_them():
    message = "zooming supports n_skills from 2 to 10"
    with pytest.raises(ValueError, match=re.escape(message) + ".*got n_skills=11"):
        bandits.make("zooming", seed=0, n_skills=11)


@pytest.mark.parametrize(
    "peak",
    [
        (0.5, 0.3, 0.2),  # 0.1 from the centre's weights (0.5, 0.25, 0.25), the first arm
        (0.2, 0.5, 0.3),  # 0.6 from them: the best weight must move there
    ],
)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_best_weight_finds_a_peak_inside_the_simplex(peak, seed):
    b = bandits.make("zooming", seed=seed, n_skills=3, alpha=0.05)
    rng = np.random.default_rng(100 + seed)
    for _ in range(2000):
        w = b.select()
        b.update(w, peak_reward(w, np.array(peak), rng))
    assert np.abs(b.best_weight() - peak).sum() < 0.15
