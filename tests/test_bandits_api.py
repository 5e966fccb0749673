"""The shared interface of the eight bandits: make, select/update, state_dict, introspection."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import bandits

D = 100  # the paper's context dimension


def build(name: str, seed: int = 0, **params) -> bandits.Bandit:
    if name == "exp3":
        params.setdefault("reward_range", (-2.0, 2.0))
    return bandits.make(name, seed=seed, **params)


def reward_of(w: np.ndarray, x: np.ndarray | None, rng: np.random.Generator) -> float:
    signal = 0.0 if x is None else 0.05 * (x[:50].mean() - x[50:].mean())
    return float(np.clip(0.9 - abs(w[0] - 0.6) + signal + 0.1 * rng.standard_normal(), -2, 2))


def play(b: bandits.Bandit, rounds: int, rng: np.random.Generator) -> list[list[float]]:
    """Play ``rounds`` rounds on a fixed problem; return the chosen weight vectors."""
    chosen = []
    for _ in range(rounds):
        x = rng.uniform(0, 5, D) if b.takes_context else None
        w = b.select(x)
        chosen.append(w.tolist())
        b.update(w, reward_of(w, x, rng), x)
    return chosen


def test_names_are_the_papers_eight_algorithms():
    assert set(bandits.NAMES) == {
        "ucb",
        "softmax",
        "exp3",
        "thompson",
        "zooming",
        "hoo",
        "linucb",
        "lints",
    }
    assert set(bandits.FINITE + bandits.CONTINUOUS + bandits.CONTEXTUAL) == set(bandits.NAMES)


@pytest.mark.parametrize("name", bandits.NAMES)
def test_select_returns_a_weight_vector_on_the_simplex(name):
    b = build(name)
    rng = np.random.default_rng(0)
    for w in play(b, 30, rng):
        w = np.array(w)
        assert w.shape == (2,)
        assert np.all(w >= 0)
        assert w.sum() == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("name", bandits.NAMES)
def test_select_returns_a_copy(name):
    b = build(name)
    x = np.full(D, 1.0) if b.takes_context else None
    w = b.select(x)
    w_given = w.copy()
    w[:] = 7.0  # the caller scribbling on it must not change the pending selection
    b.update(w_given, 0.5, x)


@pytest.mark.parametrize("name", bandits.NAMES)
def test_same_seed_gives_the_same_choices(name):
    a = play(build(name, seed=3), 40, np.random.default_rng(1))
    b = play(build(name, seed=3), 40, np.random.default_rng(1))
    assert a == b


@pytest.mark.parametrize("name", bandits.NAMES)
def test_the_global_numpy_random_state_is_never_used(name):
    # The legacy global RNG is used here on purpose: the bandits must neither read nor move it.
    np.random.seed(0)  # noqa: NPY002
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    first = play(build(name, seed=3), 30, np.random.default_rng(1))
    assert np.array_equal(np.random.get_state()[1], before)  # noqa: NPY002
    np.random.seed(12345)  # noqa: NPY002  (reseeding the global RNG changes nothing)
    assert play(build(name, seed=3), 30, np.random.default_rng(1)) == first


@pytest.mark.parametrize("name", bandits.NAMES)
def test_state_dict_json_round_trip_gives_identical_further_choices(name):
    rng = np.random.default_rng(2)
    b = build(name, seed=5)
    play(b, 40, rng)
    text = json.dumps(b.state_dict(), allow_nan=False)  # strict JSON: no NaN or Infinity
    rng_state = rng.bit_generator.state

    uninterrupted = play(b, 40, rng)

    resumed = bandits.from_state_dict(json.loads(text))
    rng.bit_generator.state = rng_state
    assert play(resumed, 40, rng) == uninterrupted

    fresh = build(name, seed=99)  # load_state_dict replaces the generator's state too
    fresh.load_state_dict(json.loads(text))
    rng.bit_generator.state = rng_state
    assert play(fresh, 40, rng) == uninterrupted


@pytest.mark.parametrize("name", bandits.NAMES)
def test_state_dict_saved_between_select_and_update_resumes_the_pending_selection(name):
    rng = np.random.default_rng(4)
    b = build(name, seed=5)
    play(b, 15, rng)
    x = rng.uniform(0, 5, D) if b.takes_context else None
    w = b.select(x)
    resumed = bandits.from_state_dict(json.loads(json.dumps(b.state_dict())))
    for bandit in (b, resumed):
        bandit.update(w, 0.25, x)
    rng_state = rng.bit_generator.state
    uninterrupted = play(b, 20, rng)
    rng.bit_generator.state = rng_state
    assert play(resumed, 20, rng) == uninterrupted


@pytest.mark.parametrize("name", bandits.NAMES)
def test_the_same_seed_gives_the_same_choices_and_other_seeds_others(name):
    def choices(seed: int) -> str:
        return json.dumps(play(build(name, seed=seed), 30, np.random.default_rng(0)))

    assert choices(3) == choices(3)
    distinct = len({choices(seed) for seed in range(8)})
    assert distinct == (2 if name == "zooming" else 8)  # zooming draws only to break one tie


@pytest.mark.parametrize("name", bandits.NAMES)
def test_introspection_consumes_no_randomness(name):
    rng = np.random.default_rng(6)
    a, b = build(name, seed=8), build(name, seed=8)
    for _ in range(25):
        x = rng.uniform(0, 5, D) if a.takes_context else None
        b.info(x)
        b.best_weight(x)
        wa, wb = a.select(x), b.select(x)
        assert np.array_equal(wa, wb)
        b.info(x)
        b.best_weight(x)
        r = reward_of(wa, x, rng)
        a.update(wa, r, x)
        b.update(wb, r, x)


@pytest.mark.parametrize("name", bandits.NAMES)
def test_best_weight_is_a_weight_vector(name):
    rng = np.random.default_rng(0)
    b = build(name)
    play(b, 30, rng)
    x = rng.uniform(0, 5, D) if b.takes_context else None
    w = b.best_weight(x)
    assert w.shape == (2,) and np.all(w >= 0) and w.sum() == pytest.approx(1.0)


@pytest.mark.parametrize("name", bandits.NAMES)
def test_params_rebuild_the_same_bandit(name):
    b = build(name, seed=1)
    again = bandits.make(name, seed=1, **json.loads(json.dumps(b.params)))
    assert again.params == b.params


@pytest.mark.parametrize("name", bandits.NAMES)
def test_defaults_list_every_parameter_make_accepts(name):
    params = bandits.defaults(name)
    assert "seed" not in params
    b = bandits.make(name, seed=0, **params)
    assert set(b.params) <= set(params)


def test_finite_bandits_report_counts_and_means_without_a_phantom_pull():
    b = build("ucb", seed=0)
    w = b.select()
    b.update(w, 0.8)
    info = b.info()
    arm = int(np.flatnonzero(info["counts"])[0])
    assert info["counts"].sum() == 1
    assert info["means"][arm] == 0.8  # not (0 + 0.8) / 2
    assert np.isnan(np.delete(info["means"], arm)).all()
    assert np.array_equal(info["arms"][arm], w)


def test_default_arms_are_the_papers_eleven_weights():
    arms = build("softmax").info()["arms"]
    assert arms.shape == (11, 2)
    assert np.allclose(arms[:, 0], np.arange(11) / 10)
    assert np.allclose(arms[:, 1], 1 - np.arange(11) / 10)


@pytest.mark.parametrize("name", bandits.FINITE + bandits.CONTEXTUAL)
def test_three_skills_use_the_simplex_grid_of_step_a_tenth(name):
    params = {"context_dim": 4} if name in bandits.CONTEXTUAL else {}
    b = build(name, n_skills=3, **params)
    arms = b.arms
    assert arms.shape == (66, 3)  # C(12, 2) compositions of 10 tenths into 3 parts
    assert np.allclose(arms.sum(axis=1), 1.0)
    assert np.allclose(arms * 10, np.round(arms * 10))
    assert len(np.unique(arms, axis=0)) == 66
    x = np.ones(4) if b.takes_context else None
    w = b.select(x)
    assert w.shape == (3,)


def test_explicit_arms_are_used_as_given():
    arms = [[0.2, 0.3, 0.5], [1.0, 0.0, 0.0]]
    b = build("thompson", arms=arms)
    assert b.n_skills == 3
    assert b.select().tolist() in arms


def test_hoo_with_three_skills_maps_the_unit_square_by_stick_breaking():
    b = build("hoo", n_skills=3, ties="first")
    w = b.select()
    # First node: the lower half of the first coordinate, u = (0.25, 0.5).
    assert w == pytest.approx([0.25, 0.75 * 0.5, 0.75 * 0.5])
    b.update(w, 0.3)
    tree = b.info()
    assert tree["lo"].shape[1] == 2
    # The children of a depth-1 node split the second coordinate.
    kids = np.flatnonzero(tree["parent"] == 1)
    assert tree["hi"][kids[0]].tolist() == [0.5, 0.5]
    assert tree["lo"][kids[1]].tolist() == [0.0, 0.5]


def test_contextual_info_gives_per_arm_estimates_for_a_context():
    b = build("linucb")
    x = np.full(D, 2.0)
    info = b.info(x)
    assert set(info) == {"arms", "counts", "means", "bonus", "scores"}
    assert np.allclose(info["means"], 0.0)
    assert np.allclose(info["bonus"], 1.0 * np.sqrt(x @ x))
    info = build("lints").info(x)
    assert set(info) == {"arms", "counts", "means", "std", "last_scores"}
    assert np.isnan(info["last_scores"]).all()


def test_hoo_info_is_the_tree():
    b = build("hoo", seed=0)
    play(b, 10, np.random.default_rng(0))
    tree = b.info()
    assert set(tree) == {"lo", "hi", "depth", "parent", "count", "mean", "U", "B"}
    assert tree["count"][0] == 10  # the root is on every path
    played = tree["count"] > 0
    assert np.isinf(tree["B"][~played]).all() and np.isnan(tree["mean"][~played]).all()
    assert np.all(tree["B"][played] <= tree["U"][played])
    # A node's count: the one round it was the played leaf H_t (never, for the root) plus its
    # children's counts.
    for node in np.flatnonzero(played):
        kids = np.flatnonzero(tree["parent"] == node)
        assert tree["count"][kids].sum() == tree["count"][node] - (node != 0)


def test_zooming_info_gives_active_arms_and_radii():
    b = build("zooming", seed=0)
    play(b, 30, np.random.default_rng(0))
    info = b.info()
    assert set(info) == {"points", "counts", "means", "radii"}
    assert info["counts"].sum() == 30
    assert np.all((info["points"] >= 0) & (info["points"] <= 1))
    assert np.all(np.diff(info["radii"][np.argsort(info["counts"])]) <= 1e-15)


def test_importing_bandits_loads_numpy_only():
    code = (
        "import sys, bandits; "
        "print(sorted({m.split('.')[0] for m in sys.modules} & "
        "{'torch', 'gymnasium', 'scipy', 'lab', 'skills', 'sklearn', 'PyXAB', 'mabwiser'}))"
    )
    root = str(Path(bandits.__file__).resolve().parent.parent)
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root
    )
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("name", bandits.NAMES)
def test_state_dict_is_a_snapshot(name):
    rng = np.random.default_rng(0)
    b = build(name)
    play(b, 10, rng)
    state = b.state_dict()
    text = json.dumps(state)
    play(b, 10, rng)
    assert json.dumps(state) == text
