"""Every bad input is a ValueError whose message names the bad value (and what is allowed)."""

import json
import math
import re

import numpy as np
import pytest

import bandits

BAD_PARAMS = [
    # (name, params, text the message must contain)
    ("ucb", {"alpha": -1.0}, "alpha must be a finite number >= 0; got -1.0"),
    ("ucb", {"alpha": math.nan}, "alpha must be a finite number >= 0; got nan"),
    ("ucb", {"alpha": "1"}, "alpha must be a finite number >= 0; got '1'"),
    ("linucb", {"alpha": -0.5}, "alpha must be a finite number >= 0; got -0.5"),
    ("zooming", {"alpha": -2}, "alpha must be a finite number >= 0; got -2"),
    ("softmax", {"tau": 0.0}, "tau must be a finite number > 0; got 0.0"),
    ("softmax", {"tau": -0.1}, "tau must be a finite number > 0; got -0.1"),
    ("exp3", {"gamma": 0.0}, "gamma must be a finite number > 0 and <= 1; got 0.0"),
    ("exp3", {"gamma": 1.5}, "gamma must be a finite number > 0 and <= 1; got 1.5"),
    ("exp3", {"reward_range": (1.0, 1.0)}, "reward_range must have low < high; got (1.0, 1.0)"),
    ("exp3", {"reward_range": 3.0}, "reward_range must be a pair (low, high)"),
    ("exp3", {"reward_range": (0, math.inf)}, "reward_range high must be a finite number"),
    ("thompson", {"sigma0": 0.0}, "sigma0 must be a finite number > 0; got 0.0"),
    ("thompson", {"sigma": -1.0}, "sigma must be a finite number > 0; got -1.0"),
    ("thompson", {"mu0": math.inf}, "mu0 must be a finite number; got inf"),
    ("hoo", {"rho": 0.0}, "rho must be a finite number > 0 and < 1; got 0.0"),
    ("hoo", {"rho": 1.0}, "rho must be a finite number > 0 and < 1; got 1.0"),
    ("hoo", {"v1": 0.0}, "v1 must be a finite number > 0; got 0.0"),
    ("hoo", {"v1": -0.2}, "v1 must be a finite number > 0; got -0.2"),
    ("hoo", {"max_depth": 0}, "max_depth must be an integer >= 1; got 0"),
    ("hoo", {"horizon": 2.5}, "horizon must be an integer >= 1; got 2.5"),
    ("zooming", {"min_radius": 0.0}, "min_radius must be a finite number > 0 and <= 1; got 0.0"),
    ("zooming", {"n_skills": 11}, "zooming supports n_skills from 2 to 10"),
    ("lints", {"R": -0.01}, "R must be a finite number >= 0; got -0.01"),
    ("lints", {"delta": 1.0}, "delta must be a finite number > 0 and < 1; got 1.0"),
    ("lints", {"epsilon": 0.0}, "epsilon must be a finite number > 0 and <= 1; got 0.0"),
    ("linucb", {"l2_lambda": 0.0}, "l2_lambda must be a finite number > 0; got 0.0"),
    ("linucb", {"context_dim": 0}, "context_dim must be an integer >= 1; got 0"),
    ("ucb", {"n_skills": 1}, "n_skills must be an integer >= 2; got 1"),
    ("hoo", {"n_skills": True}, "n_skills must be an integer >= 2; got True"),
    ("ucb", {"ties": "left"}, "ties must be one of 'random', 'first', 'last'; got 'left'"),
    (
        "ucb",
        {"arms": [[0.5, 0.6]]},
        "arm 0 must be finite weights >= 0 summing to 1; got [0.5, 0.6]",
    ),
    ("ucb", {"arms": [[1.0, 0.0], [-0.5, 1.5]]}, "arm 1 must be finite weights >= 0"),
    ("ucb", {"arms": [[1.0, 0.0], [1.0, 0.0]]}, "arms must be distinct"),
    ("ucb", {"arms": [0.5, 0.5]}, "arms must be a non-empty list of weight vectors"),
    ("ucb", {"arms": [[1.0, 0.0]], "n_skills": 3}, "arms have 2 weights each but n_skills is 3"),
]


@pytest.mark.parametrize(("name", "params", "message"), BAD_PARAMS)
def test_bad_parameter_is_a_value_error_naming_it(name, params, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        bandits.make(name, seed=0, **params)


@pytest.mark.parametrize("seed", [-1, 1.5, None, "0"])
def test_bad_seed_is_a_value_error_naming_it(seed):
    with pytest.raises(ValueError, match=re.escape(f"seed must be an integer >= 0; got {seed!r}")):
        bandits.make("ucb", seed=seed)


def test_unknown_name_lists_the_valid_names():
    with pytest.raises(ValueError, match="unknown bandit 'ucb1'; valid names: ucb, softmax, exp3"):
        bandits.make("ucb1", seed=0)


@pytest.mark.parametrize("name", bandits.NAMES)
def test_unknown_parameter_names_it_and_lists_the_valid_ones(name):
    with pytest.raises(ValueError, match=f"unknown parameter.*temperature.*{name!r}.*valid: "):
        bandits.make(name, seed=0, temperature=1.0)


def contextual(name: str = "linucb") -> bandits.Bandit:
    return bandits.make(name, seed=0, context_dim=5)


@pytest.mark.parametrize("name", bandits.CONTEXTUAL)
def test_context_of_the_wrong_length(name):
    with pytest.raises(
        ValueError, match=re.escape("context must have shape (5,) (context_dim); got shape (4,)")
    ):
        contextual(name).select(np.ones(4))


@pytest.mark.parametrize("name", bandits.CONTEXTUAL)
def test_context_with_nan(name):
    x = np.ones(5)
    x[3] = np.nan
    with pytest.raises(ValueError, match="context must be finite; got nan at index 3"):
        contextual(name).select(x)


@pytest.mark.parametrize("name", bandits.CONTEXTUAL)
def test_missing_context(name):
    with pytest.raises(
        ValueError, match=re.escape(f"{name} needs a context of shape (5,); got None")
    ):
        contextual(name).select()


def test_non_numeric_context():
    with pytest.raises(ValueError, match="context must be 5 finite numbers; got 'abcde'"):
        contextual().select("abcde")


@pytest.mark.parametrize("name", bandits.FINITE + bandits.CONTINUOUS)
def test_context_given_to_a_bandit_without_contexts(name):
    b = bandits.make(name, seed=0)
    with pytest.raises(ValueError, match=f"{name} takes no context; got context=\\[1.0, 2.0\\]"):
        b.select([1.0, 2.0])


def test_update_context_must_be_the_select_context():
    b = contextual()
    w = b.select(np.ones(5))
    with pytest.raises(ValueError, match="context different from the one given to select"):
        b.update(w, 1.0, np.zeros(5))


@pytest.mark.parametrize("name", bandits.NAMES)
@pytest.mark.parametrize("reward", [math.nan, math.inf, -math.inf, "1.0", None])
def test_non_finite_or_non_numeric_reward(name, reward):
    b = (
        bandits.make(name, seed=0, context_dim=5)
        if name in bandits.CONTEXTUAL
        else (bandits.make(name, seed=0))
    )
    x = np.ones(5) if b.takes_context else None
    w = b.select(x)
    with pytest.raises(
        ValueError, match=re.escape(f"reward must be a finite real number; got {reward!r}")
    ):
        b.update(w, reward, x)
    b.update(w, 0.5, x)  # the pending selection survives the rejected update


def test_exp3_reward_outside_its_range_is_an_error_not_a_clip():
    b = bandits.make("exp3", seed=0, reward_range=(-1.0, 1.0))
    w = b.select()
    with pytest.raises(
        ValueError, match=re.escape("reward 1.5 is outside exp3's reward_range [-1.0, 1.0]")
    ):
        b.update(w, 1.5)
    assert b.t == 0 and b.info()["counts"].sum() == 0


@pytest.mark.parametrize("name", bandits.NAMES)
def test_update_without_a_pending_selection(name):
    b = bandits.make(name, seed=0)
    x = np.ones(100) if b.takes_context else None
    with pytest.raises(ValueError, match="update\\(\\) called without a pending selection"):
        b.update(np.array([0.5, 0.5]), 1.0, x)
    w = b.select(x)
    b.update(w, 1.0, x)
    with pytest.raises(ValueError, match="without a pending selection"):
        b.update(w, 1.0, x)  # the same w twice


@pytest.mark.parametrize("name", bandits.NAMES)
def test_update_for_another_w_than_the_pending_one(name):
    b = bandits.make(name, seed=0)
    x = np.ones(100) if b.takes_context else None
    w = b.select(x)
    other = np.array([w[1], w[0]]) if w[0] != w[1] else np.array([0.123, 0.877])
    with pytest.raises(
        ValueError, match=re.escape(f"w={other!r}, which is not the pending selection")
    ):
        b.update(other, 1.0, x)
    with pytest.raises(ValueError, match="which is not the pending selection"):
        b.update(np.append(w, 0.0), 1.0, x)  # wrong shape


@pytest.mark.parametrize("name", bandits.NAMES)
def test_select_twice_without_update(name):
    b = bandits.make(name, seed=0)
    x = np.ones(100) if b.takes_context else None
    w = b.select(x)
    with pytest.raises(ValueError, match=re.escape(f"pending selection is w={w.tolist()}")):
        b.select(x)


def test_load_state_dict_of_another_algorithm_or_other_params():
    state = bandits.make("ucb", seed=0).state_dict()
    with pytest.raises(ValueError, match="state is for bandit 'ucb', not 'softmax'"):
        bandits.make("softmax", seed=0).load_state_dict(state)
    with pytest.raises(ValueError, match="state was saved with params .*'alpha': 1.4142"):
        bandits.make("ucb", seed=0, alpha=1.0).load_state_dict(state)
    with pytest.raises(ValueError, match="not a bandit state_dict"):
        bandits.make("ucb", seed=0).load_state_dict({"name": "ucb"})


def saved(name: str = "linucb") -> dict:
    """A bandit's state after a few rounds, through JSON."""
    b = bandits.make(name, seed=0, **({"context_dim": 5} if name in bandits.CONTEXTUAL else {}))
    x = np.ones(5) if b.takes_context else None
    for _ in range(3):
        b.update(b.select(x), 0.5, x)
    return json.loads(json.dumps(b.state_dict()))


@pytest.mark.parametrize("name", bandits.NAMES)
def test_from_state_dict_round_trips_every_bandit(name):
    state = saved(name)
    assert bandits.from_state_dict(state).state_dict() == state


@pytest.mark.parametrize("key", bandits.STATE_KEYS)
def test_from_state_dict_names_a_missing_key(key):
    state = saved()
    del state[key]
    with pytest.raises(ValueError, match=re.escape(f"not a bandit state_dict: it has no {key!r}")):
        bandits.from_state_dict(state)


WRONG = [
    # (key, value, text the message must contain)
    ("seed", "0", "'seed' must be int, got a string"),
    ("seed", True, "'seed' must be int, got bool True"),
    ("seed", -1, "seed must be an integer >= 0; got -1"),
    ("name", ["linucb"], "'name' must be str, got a list"),
    ("name", "linucb2", "unknown bandit 'linucb2'; valid names: ucb"),
    ("params", [1.0], "'params' must be dict, got a list"),
    ("params", {"alpha": "big"}, "alpha must be a finite number >= 0; got 'big'"),
    ("params", {"temperature": 1.0}, "unknown parameter(s) temperature for bandit 'linucb'"),
    ("params", {"seed": 1, "context_dim": 5}, "'params' must not hold 'seed'"),
    ("t", 1.5, "'t' must be int, got float 1.5"),
    ("t", -2, "'t' must be >= 0, got -2"),
    ("rng", "pcg", "'rng' must be dict, got a string"),
    ("rng", {"bit_generator": "MT19937"}, "bandit state_dict of 'linucb' does not load"),
    ("pending", "3", "'pending' must be int or null, got a string"),
    ("pending", -1, "'pending' must be >= 0, got -1"),
    ("pending", 99, "bandit state_dict of 'linucb' does not load"),
    ("pending_context", [1.0], "'pending_context' must be null or 5 numbers for 'linucb'"),
    ("state", None, "'state' must be dict, got null"),
    ("state", {"counts": []}, "its 'state' must hold A_inv, b, counts, theta; got counts"),
    ("format", 2, "does not load: not a bandit state_dict of format 1"),
]


@pytest.mark.parametrize(("key", "value", "message"), WRONG)
def test_from_state_dict_names_a_wrong_value(key, value, message):
    state = saved()
    state[key] = value
    with pytest.raises(ValueError, match=re.escape(message)):
        bandits.from_state_dict(state)


@pytest.mark.parametrize(
    ("name", "entry", "value", "message"),
    [
        (
            "linucb",
            "theta",
            [[0.0] * 5] * 10,
            "state 'theta' has shape (10, 5), its parameters give (11, 5)",
        ),
        ("linucb", "counts", ["a"] * 11, "state 'counts' must be an array of numbers"),
        ("ucb", "sums", [0.0] * 3, "state 'sums' has shape (3,), its parameters give (11,)"),
        ("hoo", "count", [1, 2], "its state's entries must have one length, got [2,"),
        ("hoo", "lo", [0.0, 0.0], "state 'lo' has shape (2,), its parameters give ('n', 1)"),
        (
            "zooming",
            "points",
            [[0.5]],
            "state 'points' has shape (1, 1), its parameters give ('n',)",
        ),
        ("hoo", "left", [99] * 9, "of 'hoo' does not load: index 99 is out of bounds"),
        ("hoo", "left", [-1.0] * 9, "of 'hoo' does not load: state 'left' must hold whole"),
        ("hoo", "depth", [0, 1, 1, 2, 2, 2.5, 2, 3, 3], "state 'depth' must hold whole numbers"),
    ],
)
def test_from_state_dict_names_an_algorithm_state_that_does_not_fit(name, entry, value, message):
    state = saved(name)
    state["state"][entry] = value
    with pytest.raises(ValueError, match=re.escape(message)):
        bandits.from_state_dict(state)


@pytest.mark.parametrize("state", [None, [], "linucb", 3])
def test_from_state_dict_of_something_else(state):
    with pytest.raises(ValueError, match="not a bandit state_dict: a JSON object is needed"):
        bandits.from_state_dict(state)
