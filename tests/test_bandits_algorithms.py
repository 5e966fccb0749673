"""Each algorithm's update against its equation, computed by hand on a small case, plus seeded
golden decisions (one behaviour per test)."""

import json
import math

import numpy as np
import pytest

import bandits
from bandits._core import packed, unpacked

# ----------------------------------------------------------------------------- golden decisions


def golden_reward(w: np.ndarray, t: int) -> float:
    return round(0.9 - abs(w[0] - 0.6) + 0.3 * math.sin(7.0 * t + 3.0 * w[0]), 12)


def golden_context_reward(w: np.ndarray, x: np.ndarray) -> float:
    return round(float((w[0] - 0.5) * (x[:50].mean() - x[50:].mean())), 12)


# First-skill weights chosen in 16 rounds with seed 7, recorded from this implementation: they
# pin down each algorithm's use of its generator and its tie rule, so any change to either
# shows up here. Sanity of the recorded values: the finite ones start with a permutation of
# the 11 arms (untried arms first, in a seeded random order, the same draws for UCB, Softmax
# and LinUCB), HOO plays dyadic midpoints, Zooming stays at 0.5 until its radius < 0.5.
GOLDEN = {
    "ucb": [1.0, 0.6, 0.7, 0.9, 0.4, 0.5, 0.8, 0.0, 0.1, 0.2, 0.3, 0.6, 0.3, 0.8, 0.2, 0.7],
    "softmax": [1.0, 0.6, 0.7, 0.9, 0.4, 0.5, 0.8, 0.0, 0.1, 0.2, 0.3, 0.8, 0.1, 0.6, 0.7, 0.4],
    "exp3": [0.6, 0.9, 0.8, 0.2, 0.3, 0.9, 0.0, 0.9, 0.8, 0.5, 0.3, 0.3, 0.2, 0.4, 0.5, 0.6],
    "thompson": [0.7, 0.4, 0.7, 0.4, 0.5, 0.3, 0.8, 0.2, 0.0, 0.4, 0.8, 0.8, 0.3, 0.3, 0.4, 0.2],
    "zooming": [0.5] * 11 + [0.9903378144, 0.9903378144, 0.0096621856, 0.0096621856, 0.9903378144],
    "hoo": [
        0.75,
        0.25,
        0.875,
        0.375,
        0.125,
        0.625,
        0.6875,
        0.4375,
        0.9375,
        0.1875,
        0.5625,
        0.8125,
        0.3125,
        0.53125,
        0.0625,
        0.65625,
    ],
    "linucb": [1.0, 0.6, 0.7, 0.9, 0.4, 0.5, 0.8, 0.0, 0.1, 0.2, 0.3, 0.8, 0.9, 0.4, 0.7, 0.6],
    "lints": [0.7, 0.4, 0.1, 0.1, 0.5, 0.3, 0.8, 0.2, 0.0, 0.4, 0.8, 0.6, 0.3, 0.3, 0.4, 0.2],
}


@pytest.mark.parametrize("name", bandits.NAMES)
def test_golden_decisions(name):
    params = {"reward_range": (-1.0, 2.0)} if name == "exp3" else {}
    b = bandits.make(name, seed=7, **params)
    contexts = np.random.default_rng(5).uniform(0, 5, (16, 100))
    chosen = []
    for t in range(16):
        x = contexts[t] if b.takes_context else None
        w = b.select(x)
        chosen.append(float(w[0]))
        r = golden_context_reward(w, x) if b.takes_context else golden_reward(w, t)
        b.update(w, r, x)
    assert chosen == pytest.approx(GOLDEN[name], abs=1e-9)


@pytest.mark.parametrize("name", ["ucb", "softmax", "linucb"])
def test_untried_arms_come_first_in_a_seeded_random_order(name):
    orders = []
    for seed in (0, 1):
        b = bandits.make(name, seed=seed)
        order = []
        for _ in range(11):
            x = np.ones(100) if b.takes_context else None
            w = b.select(x)
            order.append(round(w[0] * 10))
            b.update(w, 1.0 - abs(w[0] - 0.5), x)  # the best arm is found in round one
        assert sorted(order) == list(range(11))
        orders.append(order)
    assert orders[0] != orders[1]


@pytest.mark.parametrize(
    ("ties", "order"), [("first", list(range(11))), ("last", list(range(10, -1, -1)))]
)
def test_deterministic_tie_rules(ties, order):
    b = bandits.make("ucb", seed=0, ties=ties)
    seen = []
    for _ in range(11):
        w = b.select()
        seen.append(round(w[0] * 10))
        b.update(w, 0.0)
    assert seen == order


def test_scores_within_the_tie_tolerance_are_ties():
    b = bandits.make("ucb", seed=0, alpha=0.0, arms=[[1.0, 0.0], [0.0, 1.0]])
    for reward in (0.5, 0.5 + 1e-13):  # one pull each, means 1e-13 apart
        w = b.select()
        b.update(w, reward if w[0] == 1.0 else 0.5)
    picks = set()
    for _ in range(30):
        w = b.select()
        picks.add(w[0])
        b.update(w, 0.5)  # both means stay 0.5 (up to 1e-13): greedy keeps tying
    assert picks == {0.0, 1.0}


# ----------------------------------------------------------------------------- UCB, Eq. 10

TWO_ARMS = [[1.0, 0.0], [0.0, 1.0]]


def test_ucb_index_by_hand_after_three_rounds():
    b = bandits.make("ucb", seed=0, alpha=1.0, arms=TWO_ARMS)
    rewards = {1.0: [1.0, 0.5], 0.0: [0.0]}  # by arm (first weight): the rewards it will get
    for _ in range(2):
        w = b.select()
        b.update(w, rewards[w[0]].pop(0))
    # t = 2, each arm once: index = mean + sqrt(ln 2 / 1).
    assert b.info()["index"] == pytest.approx(
        [1.0 + math.sqrt(math.log(2)), math.sqrt(math.log(2))]
    )
    w = b.select()
    assert w.tolist() == [1.0, 0.0]
    b.update(w, rewards[1.0].pop(0))
    # t = 3: arm 0 has mean 0.75 over 2 pulls, arm 1 mean 0 over 1 pull.
    expected = [0.75 + math.sqrt(math.log(3) / 2), math.sqrt(math.log(3))]
    assert b.info()["index"] == pytest.approx(expected, rel=1e-12)
    assert b.select().tolist() == [1.0, 0.0]  # 1.4912 > 1.0481


# ----------------------------------------------------------------------------- Softmax, Eq. 11


def softmax_two_arm_bandit() -> bandits.Bandit:
    b = bandits.make("softmax", seed=3, tau=0.5, arms=TWO_ARMS)
    for _ in range(2):
        w = b.select()
        b.update(w, w[0])  # arm (1, 0) pays 1, arm (0, 1) pays 0, always
    return b


def test_softmax_probabilities_by_hand():
    p = softmax_two_arm_bandit().info()["probabilities"]
    e = math.exp(1.0 / 0.5)
    assert p == pytest.approx([e / (e + 1), 1 / (e + 1)], rel=1e-12)


def test_softmax_draws_follow_eq_11():
    b = softmax_two_arm_bandit()
    n, hits = 4000, 0
    for _ in range(n):
        w = b.select()
        hits += w[0] == 1.0
        b.update(w, w[0])  # rewards equal the means: the probabilities stay fixed
    p = math.exp(2) / (math.exp(2) + 1)
    assert abs(hits / n - p) < 4 * math.sqrt(p * (1 - p) / n)


def test_softmax_is_stable_for_large_returns():
    b = bandits.make("softmax", seed=0, tau=0.01, arms=TWO_ARMS)
    for _ in range(2):
        w = b.select()
        b.update(w, 1e6 * w[0])
    assert b.info()["probabilities"] == pytest.approx([1.0, 0.0])


# ----------------------------------------------------------------------------- Exp3, Eq. 12


def test_exp3_weights_after_one_update_by_hand():
    b = bandits.make("exp3", seed=0, gamma=0.2, reward_range=(-1.0, 3.0), arms=TWO_ARMS)
    assert b.info()["probabilities"] == pytest.approx([0.5, 0.5])
    w = b.select()
    arm = 0 if w[0] == 1.0 else 1
    b.update(w, 2.2)
    # x = (2.2 + 1) / 4 = 0.8; x_hat = x / p = 1.6; u_arm = exp(gamma * x_hat / K) = exp(0.16).
    u = np.ones(2)
    u[arm] = math.exp(0.2 * 1.6 / 2)
    expected = 0.8 * u / u.sum() + 0.2 / 2
    assert b.info()["probabilities"] == pytest.approx(expected, rel=1e-12)
    assert b.info()["probabilities"].sum() == pytest.approx(1.0)


def test_exp3_stays_finite_after_many_large_gains():
    b = bandits.make("exp3", seed=0, gamma=1.0, reward_range=(0.0, 1.0))
    for _ in range(5000):
        w = b.select()
        b.update(w, 1.0 if w[0] == 0.3 else 0.0)
    p = b.info()["probabilities"]
    assert np.all(np.isfinite(p)) and p.sum() == pytest.approx(1.0)


# ----------------------------------------------------------------------------- Thompson


def test_thompson_posterior_by_hand():
    mu0, sigma0, sigma = 0.5, 2.0, 0.5
    b = bandits.make("thompson", seed=1, mu0=mu0, sigma0=sigma0, sigma=sigma, arms=TWO_ARMS)
    received = {1.0: [], 0.0: []}
    for t in range(6):
        w = b.select()
        r = 0.25 * t - w[0]
        received[w[0]].append(r)
        b.update(w, r)
    info = b.info()
    for i, first in enumerate((1.0, 0.0)):
        rs = received[first]
        precision = 1 / sigma0**2 + len(rs) / sigma**2
        mean = (mu0 / sigma0**2 + sum(rs) / sigma**2) / precision
        assert info["posterior_mean"][i] == pytest.approx(mean, rel=1e-12)
        assert info["posterior_std"][i] == pytest.approx(1 / math.sqrt(precision), rel=1e-12)


def test_thompson_untried_arms_draw_from_the_prior():
    info = bandits.make("thompson", seed=1, mu0=0.3, sigma0=0.7).info()
    assert info["posterior_mean"] == pytest.approx([0.3] * 11)
    assert info["posterior_std"] == pytest.approx([0.7] * 11)


def test_thompson_plays_the_argmax_of_one_posterior_draw_per_arm():
    b = bandits.make("thompson", seed=4)
    for t in range(20):
        info = b.info()
        z = np.random.Generator(np.random.PCG64())
        z.bit_generator.state = b.state_dict()["rng"]  # replay the bandit's own stream
        draw = info["posterior_mean"] + info["posterior_std"] * z.standard_normal(11)
        w = b.select()
        assert w.tolist() == info["arms"][np.argmax(draw)].tolist()
        b.update(w, math.sin(t + w[0]))


# ----------------------------------------------------------------------------- LinUCB, Eq. 13-14

X1, X2, X3 = np.array([1.0, 2.0, 0.0]), np.array([0.0, 1.0, 3.0]), np.array([0.5, -1.0, 2.0])


def one_arm_linear(name: str, **params) -> bandits.Bandit:
    b = bandits.make(name, seed=0, context_dim=3, arms=[[0.5, 0.5]], **params)
    for x, r in ((X1, 1.0), (X2, -2.0)):
        w = b.select(x)
        b.update(w, r, x)
    return b


def test_linucb_a_and_b_after_two_updates_by_hand():
    b = one_arm_linear("linucb", alpha=0.7, l2_lambda=2.0)
    # A = 2 I + x1 x1^T + x2 x2^T ; b = 1 * x1 - 2 * x2
    a = np.array([[3.0, 2.0, 0.0], [2.0, 7.0, 3.0], [0.0, 3.0, 11.0]])
    bb = np.array([1.0, 0.0, -6.0])
    state = b.state_dict()["state"]
    assert unpacked(state["A_inv"])[0] == pytest.approx(np.linalg.inv(a), abs=1e-14)
    assert unpacked(state["b"])[0].tolist() == bb.tolist()
    theta = np.linalg.solve(a, bb)
    info = b.info(X3)
    assert info["means"][0] == pytest.approx(theta @ X3, rel=1e-12)
    assert info["bonus"][0] == pytest.approx(
        0.7 * math.sqrt(X3 @ np.linalg.solve(a, X3)), rel=1e-12
    )
    assert info["scores"][0] == pytest.approx(theta @ X3 + info["bonus"][0], rel=1e-12)


def test_linucb_sherman_morrison_matches_direct_inverse_after_many_updates():
    """A^-1 and theta, both kept by rank-one steps, against A and b solved directly."""
    rng = np.random.default_rng(0)
    b = bandits.make("linucb", seed=0, context_dim=100, arms=[[0.5, 0.5]])
    xs = rng.uniform(0, 5, (500, 100))
    rewards = rng.standard_normal(500)
    for x, r in zip(xs, rewards, strict=True):
        w = b.select(x)
        b.update(w, float(r), x)
    a = np.eye(100) + xs.T @ xs
    state = b.state_dict()["state"]
    a_inv = unpacked(state["A_inv"])[0]
    assert a_inv @ a == pytest.approx(np.eye(100), abs=1e-8)
    assert unpacked(state["theta"])[0] == pytest.approx(
        np.linalg.solve(a, xs.T @ rewards), abs=1e-9
    )


def test_linucb_alpha_zero_is_greedy_on_theta_x():
    b = bandits.make("linucb", seed=0, alpha=0.0, context_dim=3, arms=TWO_ARMS)
    for _ in range(2):  # an untried arm scores 0: a played arm paying -1 drops below it
        w = b.select(X1)
        b.update(w, 2.0 if w[0] == 1.0 else -1.0, X1)
    assert b.select(X1).tolist() == [1.0, 0.0]
    assert b.best_weight(X1).tolist() == [1.0, 0.0]


# ----------------------------------------------------------------------------- LinTS


def test_lints_v_by_hand():
    b = bandits.make("lints", seed=0, R=0.3, epsilon=0.4, delta=0.2, context_dim=3)
    assert b.v == pytest.approx(0.3 * math.sqrt(24 / 0.4 * 3 * math.log(1 / 0.2)), rel=1e-15)


def test_lints_score_is_theta_x_plus_v_times_its_standard_deviation_times_a_normal():
    """theta~ . x for theta~ ~ N(theta, v^2 A^-1) is N(theta . x, v^2 x^T A^-1 x): the score is
    drawn as that normal, one standard normal per arm from the bandit's generator."""
    b = one_arm_linear("lints", R=0.2, epsilon=0.5, delta=0.1)
    a = np.array([[2.0, 2.0, 0.0], [2.0, 6.0, 3.0], [0.0, 3.0, 10.0]])  # I + x1x1^T + x2x2^T
    theta = np.linalg.solve(a, X1 - 2.0 * X2)
    z = np.random.Generator(np.random.PCG64())
    z.bit_generator.state = b.state_dict()["rng"]
    std = b.v * math.sqrt(X3 @ np.linalg.solve(a, X3))
    score = theta @ X3 + std * z.standard_normal(1)[0]
    b.select(X3)
    assert b.info(X3)["last_scores"][0] == pytest.approx(score, rel=1e-9)
    assert b.info(X3)["std"][0] == pytest.approx(std)


def test_lints_scores_have_the_normal_law_of_theta_draws_x():
    """Over 20,000 rounds from one state, the drawn scores' mean and standard deviation per arm
    are those of theta~ . x with theta~ ~ N(theta_w, v^2 A_w^-1) drawn whole (Alg. 1), and the
    arms' scores are uncorrelated."""
    rng = np.random.default_rng(2)
    b = bandits.make("lints", seed=0, R=0.05, context_dim=4, arms=TWO_ARMS)
    for _ in range(30):
        x = rng.uniform(0.0, 5.0, 4)
        w = b.select(x)
        b.update(w, float(w[0] * x[0] - x[1]) / 5 + rng.normal(0.0, 0.1), x)
    x = rng.uniform(0.0, 5.0, 4)
    state = b.state_dict()
    scores = []
    for seed in range(20_000):  # the state, each time with a generator of its own
        b.load_state_dict({**state, "rng": np.random.PCG64(seed).state})
        b.select(x)
        scores.append(b.info(x)["last_scores"])
    whole = np.array(
        [rng.multivariate_normal(b.theta[k], b.v**2 * b.A_inv[k], 20_000) @ x for k in range(2)]
    ).T
    np.testing.assert_allclose(np.mean(scores, 0), whole.mean(0), atol=0.05 * whole.std(0).max())
    np.testing.assert_allclose(np.std(scores, 0), whole.std(0), rtol=0.03)
    assert abs(np.corrcoef(np.array(scores).T)[0, 1]) < 0.03  # arms drawn independently


def test_lints_with_r_zero_is_greedy():
    b = bandits.make("lints", seed=0, R=0.0, context_dim=3, arms=TWO_ARMS)
    for _ in range(2):
        w = b.select(X1)
        b.update(w, 2.0 * w[0], X1)
    for _ in range(5):
        w = b.select(X1)
        assert w.tolist() == [1.0, 0.0]
        b.update(w, 2.0, X1)


@pytest.mark.parametrize("d", [5, 100])
def test_lints_r_zero_chooses_as_linucb_alpha_zero_when_ties_go_the_same_way(d):
    """With ties broken alike (the lowest arm), they are one algorithm; with ties broken at
    random each by its own generator (the default), they part at the first tie."""
    rng = np.random.default_rng(3)
    truth = rng.normal(size=d)
    ucb = bandits.make("linucb", seed=0, alpha=0.0, context_dim=d, ties="first")
    ts = bandits.make("lints", seed=1, R=0.0, context_dim=d, ties="first")
    for _ in range(300):
        x = rng.uniform(0.0, 5.0, d)
        w = ucb.select(x)
        assert ts.select(x).tolist() == w.tolist()
        reward = float(w[0] * (truth @ x) / d + rng.normal(0.0, 0.1))
        ucb.update(w, reward, x)
        ts.update(w, reward, x)


@pytest.mark.parametrize("R", [1.0, math.sqrt(2.0)])
def test_lints_with_a_large_r_chooses_as_random_play(R):
    """At R = 1 (v about 105 at d = 100) the sampled noise outweighs what 300 rewards teach:
    fed opposite rewards, two bandits of one seed choose alike, as play blind to rewards would."""
    rng = np.random.default_rng(4)
    a, b = (bandits.make("lints", seed=0, R=R, context_dim=100) for _ in range(2))
    for _ in range(300):
        x = rng.uniform(0.0, 5.0, 100)
        w = a.select(x)
        assert b.select(x).tolist() == w.tolist()
        a.update(w, float(w[0]), x)
        b.update(w, float(-w[0]), x)


# ----------------------------------------------------------------------------- HOO


def test_hoo_u_and_b_values_on_a_three_node_tree_by_hand():
    b = bandits.make("hoo", seed=0, v1=1.0, rho=0.5, horizon=4, ties="first")
    bonus = math.sqrt(2 * math.log(4))  # sqrt(2 ln H / 1) with the given horizon H = 4
    w = b.select()
    assert w.tolist() == [0.25, 0.75]  # both children unplayed: B = inf tie -> first (left)
    b.update(w, 0.6)
    tree = b.info()
    assert tree["U"][1] == pytest.approx(0.6 + bonus + 1.0 * 0.5**1, rel=1e-15)
    assert tree["B"][1] == tree["U"][1]  # its children are unplayed (B = inf)
    assert math.isinf(tree["B"][2])
    w = b.select()
    assert w.tolist() == [0.75, 0.25]  # B_2 = inf > B_1
    b.update(w, 0.2)
    tree = b.info()
    u1 = 0.6 + bonus + 0.5
    u2 = 0.2 + bonus + 0.5
    u0 = 0.4 + math.sqrt(2 * math.log(4) / 2) + 1.0
    assert tree["count"][:3].tolist() == [2, 1, 1]
    assert tree["mean"][:3] == pytest.approx([0.4, 0.6, 0.2])
    assert tree["U"][:3] == pytest.approx([u0, u1, u2], rel=1e-15)
    assert tree["B"][:3] == pytest.approx([min(u0, max(u1, u2)), u1, u2], rel=1e-15)
    assert tree["lo"][1:7, 0].tolist() == [0.0, 0.5, 0.0, 0.25, 0.5, 0.75]
    assert tree["hi"][1:7, 0].tolist() == [0.5, 1.0, 0.25, 0.5, 0.75, 1.0]
    assert tree["parent"][1:7].tolist() == [0, 0, 1, 1, 2, 2]
    assert b.select().tolist() == [0.125, 0.875]  # B_1 > B_2, then the left unplayed child


def test_hoo_path_update_equals_recomputing_the_whole_tree():
    # horizon=None: H doubles at n = 2, 3, 5, 9, ... and triggers a full recompute; in between
    # only the played path is refreshed. Reloading a state recomputes every node from scratch.
    b = bandits.make("hoo", seed=1, v1=0.5, rho=0.7)
    rng = np.random.default_rng(0)
    for _ in range(300):
        w = b.select()
        b.update(w, 1 - abs(w[0] - 0.3) + 0.1 * rng.standard_normal())
        fresh = bandits.from_state_dict(b.state_dict())
        assert np.array_equal(fresh.info()["U"], b.info()["U"])
        assert np.array_equal(fresh.info()["B"], b.info()["B"])


def test_hoo_never_grows_beyond_max_depth():
    b = bandits.make("hoo", seed=0, max_depth=3)
    for _ in range(200):
        w = b.select()
        b.update(w, -abs(w[0] - 0.4))
    tree = b.info()
    assert tree["depth"].max() == 3
    assert len(tree["depth"]) == 15  # the complete tree of depth 3
    assert tree["count"][tree["depth"] == 3].sum() == 200 - 6  # 6 rounds reached depths 1, 2


def test_hoo_best_weight_follows_the_most_visited_path():
    b = bandits.make("hoo", seed=0, v1=0.2, rho=0.8)
    rng = np.random.default_rng(1)
    for _ in range(500):
        w = b.select()
        b.update(w, 1 - abs(w[0] - 0.3) + 0.05 * rng.standard_normal())
    assert b.best_weight()[0] == pytest.approx(0.3, abs=0.05)


def test_hoo_before_any_reward_estimates_the_midpoint():
    assert bandits.make("hoo", seed=0).best_weight().tolist() == [0.5, 0.5]


# ----------------------------------------------------------------------------- Zooming


def test_zooming_activation_and_radii_by_hand():
    b = bandits.make("zooming", seed=0, alpha=1.0, horizon=100, ties="first")
    log_h = math.log(100)
    for n in range(18):
        assert b.info()["counts"].sum() == n
        w = b.select()
        assert w.tolist() == [0.5, 0.5]  # r = sqrt(ln 100 / (1 + n)) >= 0.5 covers [0, 1]
        b.update(w, 0.7)
    assert b.info()["radii"] == pytest.approx([math.sqrt(log_h / 19)])
    # Round 19: r = 0.4923 < 0.5 leaves [0, 0.5 - r) and (0.5 + r, 1] uncovered, equally long:
    # the first (ties="first") gap's midpoint is activated and played.
    w = b.select()
    r = math.sqrt(log_h / 19)
    assert w[0] == pytest.approx((0.5 - r) / 2, rel=1e-12)
    b.update(w, 0.1)
    info = b.info()
    assert info["points"] == pytest.approx([0.5, (0.5 - r) / 2])
    assert info["counts"].tolist() == [18, 1]
    assert info["radii"] == pytest.approx([math.sqrt(log_h / 19), math.sqrt(log_h / 2)])


def test_zooming_plays_the_largest_mean_plus_twice_the_radius():
    b = bandits.make("zooming", seed=0, alpha=0.05, horizon=1000)
    rng = np.random.default_rng(3)
    for _ in range(200):
        info = b.info()
        w = b.select()
        if len(b.info()["points"]) == len(info["points"]):  # no activation this round
            index = info["means"] + 2 * info["radii"]
            assert w[0] == info["points"][np.argmax(index)]
        b.update(w, 1 - abs(w[0] - 0.7) + 0.05 * rng.standard_normal())


def test_zooming_with_alpha_zero_stops_at_min_radius():
    b = bandits.make("zooming", seed=0, alpha=0.0, min_radius=0.1)
    counts = []
    for _ in range(60):
        w = b.select()
        b.update(w, w[0])
        counts.append(len(b.info()["points"]))
    points = np.sort(b.info()["points"])
    # A point is activated only outside every ball of radius 0.1: points are > 0.1 apart, so
    # the activations stop (here after 7: the greedy longest-gap midpoints 0.05, 0.2, ...).
    assert np.min(np.diff(points)) > 0.1
    assert counts[20] == counts[-1] == len(points) <= 10


def test_a_packed_array_comes_back_bit_for_bit():
    a = np.random.default_rng(0).standard_normal((3, 4, 5)) * 1e-300
    again = unpacked(json.loads(json.dumps(packed(a))))
    assert again.shape == a.shape and again.tobytes() == a.tobytes()
    with pytest.raises(ValueError, match="not a packed float array"):
        unpacked({"shape": [2], "float64": "not base64!"})


def test_lints_loaded_between_select_and_update_shows_the_scores_its_selects_draw():
    """A state saved with a selection pending: the loaded bandit learns from the pending
    selection, and its info's last_scores are those its own selects drew, as the original's."""
    rng = np.random.default_rng(2)
    xs = rng.uniform(0, 5, (16, 100))
    b = bandits.make("lints", seed=5, R=0.5)
    for x in xs[:10]:
        b.update(b.select(x), float(rng.standard_normal()), x)
    w = b.select(xs[10])
    resumed = bandits.from_state_dict(json.loads(json.dumps(b.state_dict())))
    b.update(w, 0.5, xs[10])
    resumed.update(w, 0.5, xs[10])
    for x in xs[11:]:
        w = b.select(x)
        assert np.array_equal(resumed.select(x), w)
        scores = resumed.info(x)["last_scores"]
        assert np.all(np.isfinite(scores)) and np.array_equal(scores, b.info(x)["last_scores"])
        b.update(w, 0.5, x)
        resumed.update(w, 0.5, x)


@pytest.mark.parametrize("name", ["linucb", "lints"])
def test_a_linear_state_of_lists_still_loads_and_goes_on_alike(name):
    """States written before the arrays were packed (nested lists) resume the same."""
    rng = np.random.default_rng(1)
    xs = rng.uniform(0, 5, (40, 100))
    b = bandits.make(name, seed=3)
    for x in xs[:20]:
        b.update(b.select(x), float(rng.standard_normal()), x)
    state = b.state_dict()
    old = json.loads(json.dumps(state))
    for key in ("A_inv", "b", "theta"):
        old["state"][key] = unpacked(old["state"][key]).tolist()
    resumed = bandits.from_state_dict(old)
    for x in xs[20:]:
        w = b.select(x)
        assert np.array_equal(resumed.select(x), w)
        b.update(w, 0.5, x)
        resumed.update(w, 0.5, x)
