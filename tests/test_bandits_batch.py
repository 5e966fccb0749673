"""bandits.Batch: many bandits advanced together choose exactly what each would alone."""

import json

import numpy as np
import pytest

import bandits

D = 8  # a small context dimension keeps the linear bandits quick
SETTINGS = {
    "ucb": [{"alpha": 0.0}, {"alpha": 1.0, "ties": "first"}, {"alpha": 2.0, "ties": "last"}],
    "softmax": [{"tau": 0.1}, {"tau": 0.5, "ties": "last"}, {"tau": 0.05, "ties": "first"}],
    "exp3": [{"gamma": 0.1}, {"gamma": 0.5}, {"gamma": 1.0, "reward_range": (-3.0, 3.0)}],
    "thompson": [{"mu0": 0.1}, {"mu0": 0.5, "sigma0": 0.3}, {"sigma": 2.0, "ties": "first"}],
    "zooming": [{"alpha": 0.0}, {"alpha": 1.0, "ties": "last"}, {"alpha": 2.0}],
    "hoo": [{"v1": 0.2, "rho": 0.8}, {"v1": 0.5, "rho": 0.5, "ties": "last"}, {"horizon": 50}],
    "linucb": [{"alpha": 0.0}, {"alpha": 1.0, "ties": "first"}, {"alpha": 2.0, "l2_lambda": 3}],
    "lints": [{"R": 0.0}, {"R": 0.01}, {"R": 1.0, "ties": "last", "epsilon": 0.9}],
}
"""Per algorithm, three runs with other parameters (and tie rules) that share one batch."""


def build(name: str, seed: int, params: dict) -> bandits.Bandit:
    params = {"reward_range": (-2.0, 2.0), **params} if name == "exp3" else dict(params)
    if name in bandits.CONTEXTUAL:
        params["context_dim"] = D
    return bandits.make(name, seed=seed, **params)


def runs_of(names: list[str]) -> list[bandits.Bandit]:
    """Three runs of each algorithm, each with its own seed and parameters."""
    return [
        build(name, seed=7 * i + j, params=params)
        for i, name in enumerate(names)
        for j, params in enumerate(SETTINGS[name])
    ]


def problem(b: bandits.Bandit, t: int, run: int) -> tuple[np.ndarray | None, float]:
    """Round t's context and reward noise for a run, from a generator of (run, t) alone.
    Rewards come in steps of 0.5 and contexts are small integers, so means and scores tie."""
    rng = np.random.default_rng([run, t])
    x = rng.integers(0, 3, D).astype(float) if b.takes_context else None
    return x, float(rng.integers(-2, 3)) / 2


def reward_of(w: np.ndarray, noise: float) -> float:
    return float(np.clip(round(1.0 - abs(w[0] - 0.6), 1) + noise, -2.0, 2.0))


def play_alone(runs: list[bandits.Bandit], rounds: range) -> list[list[list[float]]]:
    """Each bandit by itself; the weights chosen, per round and run."""
    chosen = []
    for t in rounds:
        row = []
        for i, b in enumerate(runs):
            x, noise = problem(b, t, i)
            w = b.select(x)
            b.update(w, reward_of(w, noise), x)
            row.append(w.tolist())
        chosen.append(row)
    return chosen


def play_batch(batch: bandits.Batch, rounds: range) -> list[list[list[float]]]:
    """The bandits as one batch; the weights chosen, per round and run."""
    chosen = []
    for t in rounds:
        given = [problem(b, t, i) for i, b in enumerate(batch.members)]
        contexts = [x for x, _ in given]
        w = batch.select(contexts)
        rewards = [reward_of(w[i], noise) for i, (_, noise) in enumerate(given)]
        batch.update(w, rewards, contexts)
        chosen.append(w.tolist())
    return chosen


@pytest.mark.parametrize("name", bandits.NAMES)
def test_a_batch_chooses_what_each_bandit_chooses_alone(name):
    alone = play_alone(runs_of([name]), range(150))
    assert play_batch(bandits.Batch(runs_of([name])), range(150)) == alone


@pytest.mark.parametrize("name", bandits.NAMES)
def test_a_batch_leaves_each_bandit_in_the_state_it_would_reach_alone(name):
    alone, together = runs_of([name]), runs_of([name])
    play_alone(alone, range(60))
    play_batch(bandits.Batch(together), range(60))
    assert [b.state_dict() for b in together] == [b.state_dict() for b in alone]
    x = np.ones(D) if alone[0].takes_context else None
    for a, b in zip(alone, together, strict=True):
        assert np.array_equal(a.best_weight(x), b.best_weight(x))
        assert json.dumps(a.info(x), default=np.ndarray.tolist) == json.dumps(
            b.info(x), default=np.ndarray.tolist
        )


def test_a_batch_of_every_algorithm_at_once_chooses_what_each_chooses_alone():
    alone = play_alone(runs_of(list(bandits.NAMES)), range(80))
    assert play_batch(bandits.Batch(runs_of(list(bandits.NAMES))), range(80)) == alone


@pytest.mark.parametrize("name", bandits.NAMES)
def test_state_dicts_taken_mid_way_resume_a_batch_exactly(name):
    alone = play_alone(runs_of([name]), range(100))
    batch = bandits.Batch(runs_of([name]))
    first = play_batch(batch, range(50))
    saved = json.loads(json.dumps([b.state_dict() for b in batch.members]))
    resumed = bandits.Batch([bandits.from_state_dict(s) for s in saved])
    assert first + play_batch(resumed, range(50, 100)) == alone


@pytest.mark.parametrize("name", bandits.NAMES)
def test_a_member_that_loads_a_state_is_followed_by_its_batch(name):
    alone, together = runs_of([name]), runs_of([name])
    play_alone(alone, range(30))
    batch = bandits.Batch(together)
    play_batch(batch, range(10))
    together[1].load_state_dict(alone[1].state_dict())
    expected = play_alone(alone, range(30, 60))
    assert [row[1] for row in play_batch(batch, range(30, 60))] == [row[1] for row in expected]


@pytest.mark.parametrize("name", bandits.NAMES)
def test_a_member_that_loads_a_state_saved_between_select_and_update_goes_on_alike(name):
    """Between a batch's select and update, a member loads the state it had just then (its
    arrays replaced, its pending selection restored): the batch's update and later rounds
    are those of the uninterrupted runs."""
    alone = play_alone(runs_of([name]), range(40))
    batch = bandits.Batch(runs_of([name]))
    chosen = play_batch(batch, range(20))
    given = [problem(b, 20, i) for i, b in enumerate(batch.members)]
    contexts = [x for x, _ in given]
    w = batch.select(contexts)
    member = batch.members[1]
    member.load_state_dict(json.loads(json.dumps(member.state_dict())))
    batch.update(w, [reward_of(w[i], noise) for i, (_, noise) in enumerate(given)], contexts)
    assert [*chosen, w.tolist(), *play_batch(batch, range(21, 40))] == alone


def test_a_bandit_in_a_batch_may_still_be_played_by_itself():
    alone, together = runs_of(["ucb", "linucb"]), runs_of(["ucb", "linucb"])
    batch = bandits.Batch(together)
    expected = play_alone(alone, range(40))
    assert play_batch(batch, range(20)) + play_alone(together, range(20, 40)) == expected


def test_select_twice_names_the_run_and_its_pending_selection():
    batch = bandits.Batch(runs_of(["ucb"]))
    batch.select()
    with pytest.raises(ValueError, match=r"run 0 \(ucb\): select\(\) called again .*w=\["):
        batch.select()


def test_weights_other_than_the_pending_selection_are_refused_naming_them():
    batch = bandits.Batch(runs_of(["softmax"]))
    w = batch.select()
    w[2] = [0.25, 0.75]
    with pytest.raises(ValueError, match=r"run 2 \(softmax\): update\(\) got w=.*0\.25"):
        batch.update(w, [0.0, 0.0, 0.0])


def test_a_non_finite_reward_is_refused_naming_it_and_no_run_learns():
    runs = runs_of(["thompson"])
    batch = bandits.Batch(runs)
    w = batch.select()
    before = [b.state_dict() for b in runs]
    with pytest.raises(ValueError, match=r"run 1 \(thompson\): reward .* got nan"):
        batch.update(w, [0.0, float("nan"), 0.0])
    assert [b.state_dict() for b in runs] == before


def test_an_exp3_reward_outside_its_range_is_refused_before_any_run_learns():
    runs = runs_of(["ucb", "exp3"])
    batch = bandits.Batch(runs)
    w = batch.select()
    before = [b.state_dict() for b in runs]
    with pytest.raises(ValueError, match=r"reward 2\.5 is outside exp3's reward_range"):
        batch.update(w, [0.0, 0.0, 0.0, 0.0, 2.5, 0.0])
    assert [b.state_dict() for b in runs] == before


def test_a_context_of_the_wrong_shape_is_refused_naming_the_run_and_shape():
    batch = bandits.Batch(runs_of(["lints"]))
    contexts = [np.zeros(D), np.zeros(D + 1), np.zeros(D)]
    with pytest.raises(ValueError, match=r"run 1 \(lints\): context must have shape \(8,\)"):
        batch.select(contexts)


def test_a_context_for_a_context_free_bandit_is_refused():
    batch = bandits.Batch(runs_of(["hoo"]))
    with pytest.raises(ValueError, match=r"run 0 \(hoo\): hoo takes no context"):
        batch.select([np.zeros(D), None, None])


def test_bandits_of_different_numbers_of_skills_cannot_share_a_batch():
    two, three = bandits.make("ucb", seed=0), bandits.make("ucb", seed=0, n_skills=3)
    with pytest.raises(ValueError, match=r"one n_skills; got \[2, 3\]"):
        bandits.Batch([two, three])
