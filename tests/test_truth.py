"""The truth (`lab.loop.truth.Truth`): the exact mu(w) of the policy a run plays equals what that
policy scores in the real env, its best weight is the set tied for best, its level is bounded by
the game's exact optimum, and the original code's rule gives the peaked curve Eq. 9 does not.

Every comparison with sampled episodes allows 3 standard errors of the difference, from the
samples themselves (the truth's over its layouts, the episodes' over theirs)."""

import typing

import numpy as np
import pytest

import skills
from lab.commands import agent
from lab.env.game import N_OBJECTS, episode_returns
from lab.env.vector import AutoresetMode, CollectVectorEnv
from lab.loop import truth as truth_module
from lab.loop.greedy import Composed, first_max
from lab.loop.preferences import Preference
from lab.loop.sources import SKILLS, DQNSkills, load_source
from lab.loop.truth import GRID, Play, Truth
from lab.oracle.exact import greedy_returns

ORACLE = load_source("oracle")
PAPER = Preference("paper", 0)
TASK = "purple_circle|beige_square"
SHORTEST_PATH_OPTIMUM = 0.571577
"""The best mean return of the paper preset over uniform layouts, exact by enumeration (the
tau -> 0 optimum: no policy beats it in expectation; ../shared/notes/anchors.md)."""


def returns_of(truth: Truth, w: float) -> np.ndarray:
    """Each of the truth's layouts' expected return at weight w under the paper preset."""
    outcomes = truth.per_layout(w)
    values = PAPER.values()
    return outcomes[:, :N_OBJECTS] @ (values + PAPER.step_cost) - PAPER.step_cost * outcomes[:, -1]


def play_in_env(
    play: Play, w: float, episodes: int, seed: int, layouts: np.ndarray | None = None
) -> np.ndarray:
    """The returns of `episodes` episodes of the composed policy in the real vector env, on its
    own random layouts (or on `layouts`), Boltzmann actions drawn from a generator of `seed`."""
    env = CollectVectorEnv(episodes, TASK, autoreset_mode=AutoresetMode.DISABLED)
    options = None if layouts is None else {"layout": layouts}
    obs, _ = env.reset(seed=seed, options=options)
    rule, rng = skills.composition(play.rule), np.random.default_rng(seed)
    tau = play.tau if play.tau is not None else ORACLE.tau
    collected = np.full(episodes, -1)
    steps = np.zeros(episodes, dtype=np.int64)
    going = np.ones(episodes, dtype=bool)
    while going.any():
        q = rule(ORACLE.q(obs, env.state.astype(np.int64)), [w, 1.0 - w], ORACLE.tau)
        if play.policy == "greedy":
            actions = q.argmax(axis=1)
        else:
            p = np.exp((q - q.max(axis=1, keepdims=True)) / tau)
            p /= p.sum(axis=1, keepdims=True)
            actions = (rng.random((episodes, 1)) > p.cumsum(axis=1)).sum(axis=1)
        obs, _, terminated, truncated, info = env.step(actions)
        ended = going & (terminated | truncated)
        collected[ended], steps[ended] = info["collected"][ended], info["steps"][ended]
        going &= ~ended
    return episode_returns(PAPER.values()[None], collected, steps, PAPER.step_cost)


def mean_and_error(returns: np.ndarray) -> tuple[float, float]:
    return float(returns.mean()), float(returns.std(ddof=1) / np.sqrt(len(returns)))


PLAYS = {
    "greedy eq9": Play(),
    "greedy max-weighted": Play(rule="max-weighted"),
    "boltzmann eq9": Play("boltzmann"),
    "boltzmann at tau 0.2": Play("boltzmann", tau=0.2),
    "boltzmann max-weighted": Play("boltzmann", rule="max-weighted"),
}


@pytest.mark.parametrize("name", PLAYS)
def test_the_truth_is_within_3_standard_errors_of_episodes_in_the_env(name: str) -> None:
    """Independent samples: the truth's 3,000 layouts against 3,000 episodes on the env's own."""
    play, w = PLAYS[name], 0.3
    exact, exact_error = mean_and_error(returns_of(Truth(ORACLE, 3000, play=play), w))
    sampled, sampled_error = mean_and_error(play_in_env(play, w, 3000, seed=11))
    assert abs(exact - sampled) <= 3 * np.hypot(exact_error, sampled_error), (exact, sampled)


@pytest.mark.parametrize("tau", [None, 0.1])
def test_the_boltzmann_truth_is_the_mean_of_many_sampled_episodes_on_its_layouts(tau) -> None:
    """The same 300 layouts, 40 sampled episodes each: only the actions' sampling is noise."""
    play, w = Play("boltzmann", tau=tau), 0.5
    truth = Truth(ORACLE, 300, play=play)
    exact = returns_of(truth, w)
    sampled = play_in_env(play, w, 40 * 300, seed=5, layouts=np.repeat(truth.layouts, 40, axis=0))
    noise = sampled - np.repeat(exact, 40)
    assert abs(noise.mean()) <= 3 * noise.std(ddof=1) / np.sqrt(len(noise))


def test_the_boltzmann_truth_is_not_the_greedy_one() -> None:
    """A Boltzmann run's regret is counted against its own truth: a lower level than greedy's."""
    greedy = Truth(ORACLE, 1000).curve(PAPER.values(), PAPER.step_cost)
    boltzmann = Truth(ORACLE, 1000, play=Play("boltzmann")).curve(PAPER.values(), PAPER.step_cost)
    assert boltzmann.max() < greedy.max() - 0.01


@pytest.fixture(scope="module")
def large() -> Truth:
    """The runs' default truth: the oracle's skills, greedy Eq. 9, 15,000 layouts."""
    return Truth(ORACLE, truth_module.LAYOUTS)


def test_the_tie_set_of_the_paper_preset_holds_its_symmetric_weight_05(large: Truth) -> None:
    best = large.best(PAPER.values(), PAPER.step_cost)
    assert best.low <= 0.5 <= best.high
    assert abs(best.midpoint - 0.5) <= 0.05


def test_the_game_optimum_bounds_the_truths_level_within_its_standard_error(large: Truth) -> None:
    best = large.best(PAPER.values(), PAPER.step_cost)
    assert best.standard_error <= 0.002  # the default layouts are enough
    assert best.mean_reward <= SHORTEST_PATH_OPTIMUM + best.standard_error
    assert best.mean_reward >= SHORTEST_PATH_OPTIMUM - 3 * best.standard_error  # and near it
    errors = large.standard_errors(PAPER.values(), PAPER.step_cost)
    assert errors[1:-1].max() <= 0.002  # at w = 0 and 1, one goal only: 0.0024


def test_the_max_weighted_rule_gives_a_peaked_curve_and_eq9_a_flat_one() -> None:
    """The original code's max_i w_i Q_i scales values: a weight far from 0.5 lets the lesser
    skill's whole Q fall below the other's, so mu drops; Eq. 9 only shifts Q by tau log w."""
    mu = {
        rule: dict(
            zip(
                GRID,
                Truth(ORACLE, 2000, play=Play(rule=rule)).curve(PAPER.values(), PAPER.step_cost),
                strict=True,
            )
        )
        for rule in skills.RULES
    }
    peaked = mu["max-weighted"]
    assert peaked[0.1] < peaked[0.3] < peaked[0.5] > peaked[0.7] > peaked[0.9]
    assert peaked[0.5] - peaked[0.1] > 0.05
    assert abs(mu["eq9"][0.5] - mu["eq9"][0.1]) < 0.002


def test_the_command_line_offers_what_the_truth_and_skills_take() -> None:
    assert agent.LAYOUTS == truth_module.LAYOUTS
    hints = typing.get_type_hints(agent.AgentSettings)
    assert typing.get_args(hints["compose"]) == tuple(skills.RULES)
    assert typing.get_args(hints["policy"]) == truth_module.POLICIES


@pytest.mark.parametrize(
    "bad, message",
    [
        (lambda: Play("softmax"), "unknown policy 'softmax'; policies: greedy, boltzmann"),
        (lambda: Play(rule="sum"), "unknown composition rule 'sum'; rules: eq9, max-weighted"),
        (lambda: Play("boltzmann", tau=0.0), "tau"),
        (lambda: Play("greedy", tau=0.1), "for the boltzmann policy only"),
        (lambda: load_source("oracle", tau=-1.0), "tau"),
    ],
)
def test_a_bad_play_is_refused_naming_it(bad, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        bad()


def test_learned_skills_values_are_computed_only_where_the_greedy_policy_goes() -> None:
    shipped, everywhere = (
        Truth(load_source("shipped"), 300),
        Truth(DQNSkills(SKILLS, per_cell=False), 300),
    )
    curves = [t.curve(PAPER.values(), PAPER.step_cost) for t in (shipped, everywhere)]
    np.testing.assert_array_equal(*curves)
    assert shipped.value_maps.known.mean() < 0.3  # about 11 of a layout's 58 cells
    known = shipped.value_maps.known
    np.testing.assert_allclose(
        shipped.value_maps.values[:, known], everywhere.maps[:, known], rtol=0, atol=1e-5
    )


def test_the_boltzmann_truth_of_learned_skills_takes_every_cell(tmp_path) -> None:
    truth = Truth(load_source("shipped"), 40, play=Play("boltzmann"), cache=tmp_path)
    truth.tabulate()
    assert truth.value_maps.known.all()
    again = Truth(load_source("shipped"), 40, play=Play("boltzmann"), cache=tmp_path)
    assert again.value_maps.loaded and again.value_maps.known.all()  # read back, all of it
    np.testing.assert_array_equal(
        again.curve(PAPER.values(), 0.1), truth.curve(PAPER.values(), 0.1)
    )


@pytest.mark.parametrize("damage", ["a flipped byte", "cut short", "no checksum"])
def test_a_damaged_cache_is_computed_again_never_trusted(tmp_path, damage) -> None:
    truth = Truth(load_source("shipped"), 40, cache=tmp_path)
    truth.tabulate()
    (kept,) = tmp_path.iterdir()
    files = sorted(kept.glob("*.npy"))
    assert {f.name for f in files} >= {"maps.npy", "known.npy"} and len(files) == 4
    for path in files:  # the value maps, and the grid's means and outcomes
        data = bytearray(path.read_bytes())
        if damage == "a flipped byte":
            data[-5] ^= 0x10  # in the array's bytes, past its header: np.load reads it fine
            path.write_bytes(bytes(data))
        elif damage == "cut short":
            path.write_bytes(bytes(data[: len(data) // 2]))
        else:
            path.with_suffix(".sha256").unlink()
    again = Truth(load_source("shipped"), 40, cache=tmp_path)
    assert not again.value_maps.loaded
    np.testing.assert_array_equal(
        again.curve(PAPER.values(), 0.1), truth.curve(PAPER.values(), 0.1)
    )
    third = Truth(load_source("shipped"), 40, cache=tmp_path)  # the cache mended: read back
    assert third.value_maps.loaded
    np.testing.assert_array_equal(
        third.curve(PAPER.values(), 0.1), truth.curve(PAPER.values(), 0.1)
    )


def played_by_greedy_returns(truth: Truth, w: np.ndarray) -> np.ndarray:
    """Each layout's outcomes [layouts, 7] at weights w, the straightforward way: the rule's
    composition of the whole value maps, played by the public `greedy_returns`."""
    q = skills.composition(truth.play.rule)(truth.maps, w, truth.tau)
    _, steps, got = greedy_returns(q, truth.layouts, np.zeros(N_OBJECTS), max_steps=truth.max_steps)
    out = np.zeros((len(truth.layouts), N_OBJECTS + 1))
    out[np.flatnonzero(got >= 0), got[got >= 0]] = 1.0
    out[:, N_OBJECTS] = steps
    return out


FAST_CASES = {
    "oracle, eq9, two skills": ("oracle", SKILLS, "eq9", 1000),
    "oracle, max-weighted, two skills": ("oracle", SKILLS, "max-weighted", 1000),
    "oracle, eq9, three skills": ("oracle", (*SKILLS, "blue_circle"), "eq9", 1000),
    "oracle, max-weighted, three skills": (
        "oracle",
        (*SKILLS, "blue_circle"),
        "max-weighted",
        1000,
    ),
    "oracle, eq9, cut short at 6 steps": ("oracle", SKILLS, "eq9", 6),
    "shipped, eq9, two skills": ("shipped", SKILLS, "eq9", 1000),
    "shipped, max-weighted, two skills": ("shipped", SKILLS, "max-weighted", 1000),
}


@pytest.mark.parametrize("case", FAST_CASES)
def test_the_fast_greedy_play_gives_the_straightforward_outcomes_bit_for_bit(case: str) -> None:
    """`lab.loop.greedy` against `greedy_returns` on the public rule's composition: the grid's
    weights (0 and 1 among them) and new random ones, each layout's outcome and the means."""
    spec, names, rule, max_steps = FAST_CASES[case]
    truth = Truth(load_source(spec, names=names), 400, max_steps, play=Play(rule=rule))
    rng = np.random.default_rng(3)
    new = rng.dirichlet(np.ones(len(names)), 6)
    new[0] = np.eye(len(names))[-1] * 3e-5 + np.eye(len(names))[0] * (1 - 3e-5)
    truth.prepare(new)  # together, as a run's iteration asks
    fast = [truth.per_layout(w) for w in (*truth.weights[::5], *new)]
    means = [np.append(*truth.outcomes(w)) for w in (*truth.weights[::5], *new)]
    for w, outcomes, mean in zip((*truth.weights[::5], *new), fast, means, strict=True):
        expected = played_by_greedy_returns(truth, w)  # truth.maps: every cell, visited ones kept
        np.testing.assert_array_equal(outcomes, expected)
        np.testing.assert_array_equal(mean, expected.sum(axis=0) / len(truth.layouts))
    if rule == "max-weighted" or max_steps < 10:  # games in a cycle, or cut short, were played
        assert any((outcomes[:, -1] == max_steps).any() for outcomes in fast)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("rule", list(skills.RULES))
@pytest.mark.parametrize("n_skills", [2, 3, 6])
def test_the_greedy_actions_are_the_argmax_of_the_public_rule(dtype, rule, n_skills) -> None:
    """Ties, weights of 0, a huge Q / tau, and an inf or nan Q in some games: the same actions
    as `np.argmax` of `skills.compose` / `skills.max_weighted`, game by game."""
    rng = np.random.default_rng(n_skills)
    ws = rng.dirichlet(np.ones(n_skills), 7)
    ws[0] = np.eye(n_skills)[0]
    ws[1, 0] = 0.0
    q = rng.normal(size=(n_skills, 5000, 5)).round(1).astype(dtype)  # rounded: many ties
    q[:, ::7, 4] = q[:, ::7, 2]
    q[:, 1::97] *= 1e4
    weight = rng.integers(0, len(ws), 5000)
    composed = Composed(ws, rule, 0.05)
    public = skills.composition(rule)
    for special in (None, np.inf, -np.inf, np.nan):
        if special is not None:
            q[rng.integers(0, n_skills), rng.integers(0, 5000, 3), rng.integers(0, 5, 3)] = special
        with np.errstate(invalid="ignore", over="ignore"):
            expected = public(q, ws[weight].T, 0.05).argmax(axis=-1)
            np.testing.assert_array_equal(composed.actions(q, weight), expected)


def test_first_max_takes_the_first_of_tied_actions_as_argmax_does() -> None:
    values = np.array(
        [[1.0, 2.0, 2.0, 0.0, 2.0], [0.0, 0.0, 0.0, 0.0, 0.0], [-1, -2, -3, -4, -0.5]]
    )
    np.testing.assert_array_equal(first_max(values.T.copy()), values.argmax(axis=1))
