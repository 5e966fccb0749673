"""Cross-checks against public libraries (test-only dependencies): PyXAB's HOO, MABWiser's LinUCB.

HOO versus ``PyXAB.algos.HOO.T_HOO`` (PyXAB 0.3). Where the definitions agree they pick the
same points; the settings that make them agree, and why:

* horizon: T_HOO's U-value uses ln(rounds) for its fixed ``rounds``; ours uses ln H with H the
  given ``horizon`` while n <= horizon, so ``horizon=rounds`` (the anytime default instead uses
  the next power of two of n, see ``bandits._core``);
* depth: T_HOO expands the played leaf only while its depth <= D = ceil((ln(rounds) / 2 -
  ln(1 / nu)) / ln(1 / rho)), so its nodes reach depth D + 1: ``max_depth = D + 1``;
* ties: T_HOO scans the children with ``>=`` and so takes the right child on a tie (notably
  between two unplayed children, B = inf); ours default to a seeded fair coin, as in the paper:
  ``ties="last"``;
* both start with the root already split (the paper's T = {root}), play the cell midpoint, and
  keep the mean as a sum over count (PyXAB sums a list each round: the same value up to
  rounding, which only matters on exact ties, absent from the reward function used here).

The reward is a deterministic function of the point, so both see the same reward sequence
without sharing a random stream. PyXAB recomputes every node each round (quadratic), so the
runs are kept short.

LinUCB versus ``mabwiser.mab.MAB(arms, LearningPolicy.LinUCB(alpha, l2_lambda=1))`` (MABWiser
2.7). Same definition: ridge A = l2_lambda I + X^T X per arm, score x.beta + alpha *
sqrt(x A^-1 x). Differences: MABWiser re-inverts A with ``np.linalg.inv`` after each fit, ours
updates A^-1 by Sherman-Morrison (scores equal to ~1e-12 relative after 1000 updates); MABWiser's
``np.argmax`` takes the first arm on a tie (the untried arms tie exactly at the start), ours
``ties="first"`` does the same, the default picks a seeded random one. MABWiser needs a first
``fit`` before ``predict``: round 1 has every arm untried, and MABWiser's LinUCB would also
take the first.
"""

import math

import numpy as np
import pytest

import bandits

PyXAB_HOO = pytest.importorskip("PyXAB.algos.HOO")
mabwiser_mab = pytest.importorskip("mabwiser.mab")
threadpoolctl = pytest.importorskip("threadpoolctl")  # installed with MABWiser's scikit-learn


@pytest.fixture(autouse=True)
def one_blas_thread():
    # MABWiser re-inverts a 100 x 100 matrix every round; multi-threaded OpenBLAS on a busy
    # 2-core machine makes that up to ~50x slower. One thread changes no result.
    with threadpoolctl.threadpool_limits(limits=1, user_api="blas"):
        yield


def hoo_reward(w: float) -> float:
    return 0.5 + 0.4 * math.sin(7.3 * w + 0.2) * math.exp(-w) + 0.05 * math.cos(31.0 * w)


@pytest.mark.parametrize(("v1", "rho"), [(1.0, 0.5), (0.2, 0.8), (0.7, 0.4)])
def test_hoo_picks_the_same_points_as_pyxab(v1, rho):
    rounds = 400
    depth = math.ceil((math.log(rounds) / 2 - math.log(1 / v1)) / math.log(1 / rho))
    theirs = PyXAB_HOO.T_HOO(nu=v1, rho=rho, rounds=rounds, domain=[[0.0, 1.0]])
    ours = bandits.make(
        "hoo", seed=0, v1=v1, rho=rho, horizon=rounds, max_depth=depth + 1, ties="last"
    )
    for t in range(1, rounds + 1):
        point = theirs.pull(t)[0]
        w = ours.select()
        assert w[0] == point, f"round {t}: ours {w[0]}, PyXAB {point}"
        reward = hoo_reward(point)
        theirs.receive_reward(t, reward)
        ours.update(w, reward)
    assert ours.info()["depth"].max() == depth + 1  # the truncation was reached


@pytest.mark.parametrize("alpha", [0.0, 1.0, 2.0])
def test_linucb_decisions_equal_mabwisers(alpha):
    n_arms, d, rounds = 11, 100, 250
    rng = np.random.default_rng(3)
    theta = rng.normal(0.0, 0.1, (n_arms, d))
    contexts = rng.uniform(0.0, 5.0, (rounds, d))
    noise = rng.normal(0.0, 0.1, rounds)

    ours = bandits.make("linucb", seed=0, alpha=alpha, ties="first")
    theirs = mabwiser_mab.MAB(
        list(range(n_arms)), mabwiser_mab.LearningPolicy.LinUCB(alpha=alpha, l2_lambda=1), seed=0
    )
    for t, x in enumerate(contexts):
        w = ours.select(x)
        arm = round(w[0] * 10)  # arm i is the weight vector (i / 10, 1 - i / 10)
        expected = theirs.predict(x[None, :]) if t else 0  # round 1: all tie, first arm
        assert arm == expected, f"round {t}"
        reward = float(theta[arm] @ x + noise[t])
        ours.update(w, reward, x)
        fit = theirs.partial_fit if t else theirs.fit
        fit([arm], [reward], x[None, :])


def test_linucb_scores_equal_mabwisers_expectations():
    rng = np.random.default_rng(4)
    contexts = rng.uniform(0.0, 5.0, (40, 100))
    ours = bandits.make("linucb", seed=0, alpha=1.5)
    theirs = mabwiser_mab.MAB(list(range(11)), mabwiser_mab.LearningPolicy.LinUCB(alpha=1.5))
    decisions, rewards = [], []
    for x in contexts:
        w = ours.select(x)
        decisions.append(round(w[0] * 10))
        rewards.append(float(rng.standard_normal()))
        ours.update(w, rewards[-1], x)
    theirs.fit(decisions, rewards, contexts)
    x = rng.uniform(0.0, 5.0, 100)
    expected = theirs.predict_expectations(x[None, :])
    assert ours.info(x)["scores"] == pytest.approx([expected[a] for a in range(11)], rel=1e-9)


def test_linucb_with_random_ties_differs_from_mabwiser_only_on_ties():
    rng = np.random.default_rng(5)
    contexts = rng.uniform(0.0, 5.0, (30, 100))
    ours = bandits.make("linucb", seed=1, alpha=1.0)  # ties="random"
    theirs = mabwiser_mab.MAB(list(range(11)), mabwiser_mab.LearningPolicy.LinUCB(alpha=1.0))
    differed = 0
    for t, x in enumerate(contexts):
        w = ours.select(x)
        arm = round(w[0] * 10)
        if t:
            scores = theirs.predict_expectations(x[None, :])
            best = max(scores.values())
            assert scores[arm] >= best - 1e-9 * abs(best)  # ours is one of MABWiser's maxima
            differed += arm != theirs.predict(x[None, :])
        reward = float(rng.standard_normal())
        ours.update(w, reward, x)
        (theirs.partial_fit if t else theirs.fit)([arm], [reward], x[None, :])
    assert differed > 0  # the untried arms tie exactly: the seeded pick is not the first arm
