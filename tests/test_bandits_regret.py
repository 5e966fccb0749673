"""Regret on synthetic problems with fixed seeds: sublinear, and clearly below uniform play.

Regret here is pseudo-regret: the sum over rounds of (best true mean - true mean of the chosen
arm), averaged over seeds, so the reward noise only enters through the decisions.

Thresholds (T = 1000 rounds and 4T = 4000 rounds of the same runs):

* sublinear: ``R(4T) < c * 4 * R(T)`` with ``c = 0.75``, i.e. a ratio R(4T) / R(T) < 3. Linear
  regret (uniform play, or a learner that stopped learning) has ratio 4. The algorithms' bounds
  grow far slower: UCB and Thompson O(log T) on a finite problem (ratio -> ln 4T / ln T ~ 1.2),
  HOO and Zooming O(sqrt(T log T)) on a 1-D function whose peak is linear (near-optimality and
  zooming dimension 0: ratio ~ 2 sqrt(ln 4T / ln T) ~ 2.2), LinUCB and LinTS O(d sqrt(T)) up to
  logs (ratio <= ~2.2, and much less once the 11 x 100 parameters are learnt). c = 0.75 sits
  between ~2.2 plus an early transient and 4, with margin both ways; measured ratios are noted
  beside each case.
* clearly below uniform: ``R(4T) < 0.5 * U(4T)``, U the exact expected regret of uniform play.

Softmax with a fixed temperature and Exp3 with a fixed gamma keep exploring at a fixed rate, so
their regret is linear by design: for them the checks are that they are far below uniform and
that their late per-round regret is near the rate their exploration implies (Softmax) or well
below their early per-round regret (Exp3).
"""

import math

import numpy as np
import pytest

import bandits

T = 1000
C = 0.75
SEEDS = range(5)

# Finite problem: the 11 default arms, true means 0.9 - |w - 0.6| (gaps 0.1, 0.2, ...).
W = np.linspace(0.0, 1.0, 11)
MU = 0.9 - np.abs(W - 0.6)
NOISE = 0.3


def finite_regret(name: str, seed: int, bernoulli: bool = False, **params) -> np.ndarray:
    b = bandits.make(name, seed=seed, **params)
    rng = np.random.default_rng(1000 + seed)
    gaps = np.empty(4 * T)
    for t in range(4 * T):
        w = b.select()
        i = round(w[0] * 10)
        r = float(rng.random() < MU[i]) if bernoulli else MU[i] + NOISE * rng.standard_normal()
        b.update(w, r)
        gaps[t] = MU.max() - MU[i]
    return np.cumsum(gaps)


def mean_regret(run, **kwargs) -> np.ndarray:
    return np.mean([run(seed=seed, **kwargs) for seed in SEEDS], axis=0)


def assert_sublinear_and_below_uniform(regret: np.ndarray, uniform_4t: float) -> None:
    assert regret[-1] < C * 4 * regret[T - 1], (regret[T - 1], regret[-1])
    assert regret[-1] < 0.5 * uniform_4t, (regret[-1], uniform_4t)


UNIFORM_FINITE_4T = 4 * T * (MU.max() - MU.mean())


def test_ucb_regret_is_sublinear():
    # measured: R(T) 146, R(4T) 333 (ratio 2.3), uniform 1127
    regret = mean_regret(finite_regret, name="ucb", alpha=math.sqrt(2))
    assert_sublinear_and_below_uniform(regret, UNIFORM_FINITE_4T)


def test_thompson_regret_is_sublinear():
    # known noise sigma = 0.3; measured: R(T) 31, R(4T) 39 (ratio 1.25)
    regret = mean_regret(finite_regret, name="thompson", sigma=NOISE)
    assert_sublinear_and_below_uniform(regret, UNIFORM_FINITE_4T)


def test_softmax_regret_is_far_below_uniform_at_its_boltzmann_rate():
    tau = 0.05  # small against the gaps (0.1): the regime where Softmax is meant to work
    regret = mean_regret(finite_regret, name="softmax", tau=tau)
    p = np.exp((MU - MU.max()) / tau)
    rate = float((MU.max() - MU) @ (p / p.sum()))  # Eq. 11 over the true means: 0.028
    late = (regret[-1] - regret[T - 1]) / (3 * T)  # measured 0.022 (R(4T) 90 vs uniform 1127)
    assert regret[-1] < 0.15 * UNIFORM_FINITE_4T
    assert late < 1.25 * rate


def test_exp3_regret_is_below_uniform_and_falls_over_time():
    # Bernoulli rewards in the declared range [0, 1]; measured: R(4T) 407 vs uniform 1127, late
    # per-round regret 0.073 vs 0.187 in the first T rounds.
    regret = mean_regret(
        finite_regret, name="exp3", bernoulli=True, gamma=0.1, reward_range=(0.0, 1.0)
    )
    early = regret[T - 1] / T
    late = (regret[-1] - regret[T - 1]) / (3 * T)
    assert regret[-1] < 0.5 * UNIFORM_FINITE_4T
    assert late < 0.6 * early


# Continuous problem: f(w) = 0.9 - |w - 0.3|, 1-Lipschitz, Gaussian noise 0.1.


def f(w: float) -> float:
    return 0.9 - abs(w - 0.3)


def continuous_regret(name: str, seed: int, **params) -> np.ndarray:
    b = bandits.make(name, seed=seed, **params)
    rng = np.random.default_rng(1000 + seed)
    gaps = np.empty(4 * T)
    for t in range(4 * T):
        w = b.select()
        b.update(w, f(w[0]) + 0.1 * rng.standard_normal())
        gaps[t] = 0.9 - f(w[0])
    return np.cumsum(gaps)


UNIFORM_CONTINUOUS_4T = 4 * T * (0.9 - (0.9 - (0.3**2 + 0.7**2) / 2))  # E|U - 0.3| = 0.29


def test_hoo_regret_is_sublinear():
    # the paper's best (v1, rho) = (0.2, 0.8), known horizon 4T; measured: R(T) 113, R(4T) 269
    # (ratio 2.4), uniform 1160
    regret = mean_regret(continuous_regret, name="hoo", v1=0.2, rho=0.8, horizon=4 * T)
    assert_sublinear_and_below_uniform(regret, UNIFORM_CONTINUOUS_4T)


def test_zooming_regret_is_sublinear():
    # alpha = 1, known horizon 4T; measured: R(T) 124, R(4T) 291 (ratio 2.4)
    regret = mean_regret(continuous_regret, name="zooming", alpha=1.0, horizon=4 * T)
    assert_sublinear_and_below_uniform(regret, UNIFORM_CONTINUOUS_4T)


# Contextual problem: 11 arms with payoff theta_w . x, theta_w ~ N(0, 0.1^2 I_100), contexts
# uniform in [0, 5]^100 (as in the paper), Gaussian noise 0.1.


def contextual_regret(name: str, seed: int, **params) -> tuple[np.ndarray, np.ndarray]:
    b = bandits.make(name, seed=seed, **params)
    rng = np.random.default_rng(1000 + seed)
    theta = rng.normal(0.0, 0.1, (11, 100))
    gaps, uniform = np.empty(4 * T), np.empty(4 * T)
    for t in range(4 * T):
        x = rng.uniform(0.0, 5.0, 100)
        payoff = theta @ x
        w = b.select(x)
        i = round(w[0] * 10)
        b.update(w, payoff[i] + 0.1 * rng.standard_normal(), x)
        gaps[t] = payoff.max() - payoff[i]
        uniform[t] = payoff.max() - payoff.mean()
    return np.cumsum(gaps), np.cumsum(uniform)


@pytest.mark.parametrize(
    ("name", "params"),
    [
        # measured: R(T) 2618, R(4T) 3298 (ratio 1.26), uniform 16174
        ("linucb", {"alpha": 1.0}),
        # the paper's best R = 0.01 (v = 0.58 at d = 100; the theory's v for R = noise = 0.1
        # would be 5.8 and explore for far longer than 4T); measured: ratio 1.41, R(4T) 4352
        ("lints", {"R": 0.01}),
    ],
)
def test_contextual_regret_is_sublinear(name, params):
    runs = [contextual_regret(name, seed, **params) for seed in (0, 1)]
    regret = np.mean([r for r, _ in runs], axis=0)
    uniform = np.mean([u for _, u in runs], axis=0)
    assert_sublinear_and_below_uniform(regret, uniform[-1])
