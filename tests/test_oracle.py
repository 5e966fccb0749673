"""The exact oracle: soft Bellman fixed points, Eq. 8 = Eq. 9, and the game's known figures."""

import numpy as np
import pytest

from lab.env.game import FREE_CELLS, N_FREE, NEXT_CELL, PICKUP, random_layouts, task_rewards
from lab.oracle import DISTANCES, greedy_returns, shortest_path_values, soft_value_iteration
from skills import compose


def layouts(n: int, seed: int = 0) -> np.ndarray:
    return random_layouts(np.random.default_rng(seed), n)


def bellman_residual(layout, object_rewards, q, tau, gamma, step_reward=-0.1):
    """max |Q - T Q| for one layout, written out cell by cell, independently of the oracle."""
    objects = {int(cell): reward for cell, reward in zip(layout[1:], object_rewards, strict=True)}
    index = {int(cell): f for f, cell in enumerate(FREE_CELLS)}

    def value(f):
        return tau * np.log(np.mean(np.exp(q[f] / tau)))

    worst = 0.0
    for f, cell in enumerate(FREE_CELLS):
        for action in range(5):
            if action == PICKUP and int(cell) in objects:
                target = objects[int(cell)]
            else:
                target = step_reward + gamma * value(index[int(NEXT_CELL[cell, action])])
            worst = max(worst, abs(q[f, action] - target))
    return worst


@pytest.mark.parametrize(("tau", "gamma"), [(0.05, 1.0), (0.3, 1.0), (1.0, 1.0), (0.5, 0.9)])
def test_oracle_q_is_a_soft_bellman_fixed_point(tau, gamma):
    batch = layouts(3)
    rewards = np.array([1.0, -1.0, 0.5, -0.2, -1.0, 0.0])
    soft = soft_value_iteration(batch, rewards, tau, gamma)
    assert soft.q.shape == (3, N_FREE, 5) and soft.v.shape == (3, N_FREE)
    for layout, q in zip(batch, soft.q, strict=True):
        assert bellman_residual(layout, rewards, q, tau, gamma) <= 1e-9


def test_values_are_per_layout_and_rewards_may_differ_per_layout():
    batch = layouts(4)
    rewards = np.random.default_rng(1).uniform(-1, 1, (4, 6))
    together = soft_value_iteration(batch, rewards, 0.2)
    for i in range(4):
        alone = soft_value_iteration(batch[i], rewards[i], 0.2)
        np.testing.assert_allclose(together.q[i], alone.q[0], atol=1e-12)


def test_eq8_composed_task_has_exactly_the_eq9_composition_of_base_qs():
    rng = np.random.default_rng(7)
    tasks = ["purple_circle", "beige_square", "blue_circle"]
    base_rewards = np.stack([task_rewards(task) for task in tasks])
    for trial in range(6):
        tau = rng.uniform(0.05, 1.0)
        n_tasks = 2 + trial % 2
        weights = rng.dirichlet(np.ones(n_tasks))
        batch = layouts(5, seed=trial)
        # Eq. 8, written out: each object's composed terminal reward.
        r_w = tau * np.log((weights[:, None] * np.exp(base_rewards[:n_tasks] / tau)).sum(axis=0))
        composed_task = soft_value_iteration(batch, r_w, tau).q
        base_qs = np.stack([soft_value_iteration(batch, r, tau).q for r in base_rewards[:n_tasks]])
        np.testing.assert_allclose(compose(base_qs, weights, tau), composed_task, rtol=0, atol=1e-9)


def test_as_tau_goes_to_zero_the_greedy_policy_takes_a_shortest_path():
    batch = layouts(20)
    rewards = task_rewards("purple_circle")
    soft = soft_value_iteration(batch, rewards, tau=1e-3)
    best = shortest_path_values(batch, rewards)
    np.testing.assert_allclose(soft.v, best, atol=0.02)  # the KL cost is tau * log 5 per step
    free_index = {int(cell): f for f, cell in enumerate(FREE_CELLS)}
    for layout, q, value in zip(batch, soft.q, best, strict=True):
        goal = int(layout[1])
        for f, cell in enumerate(FREE_CELLS):
            action = int(np.argmax(q[f]))
            if action == PICKUP:
                assert int(cell) == goal
            else:  # every greedy move brings the agent one move closer to the goal
                after = free_index[int(NEXT_CELL[cell, action])]
                assert np.isclose(value[after], value[f] + 0.1)


def test_distances_match_the_game_figures_computed_by_enumeration():
    off_diagonal = ~np.eye(N_FREE, dtype=bool)
    assert DISTANCES.max() == 14
    assert DISTANCES[off_diagonal].mean() == pytest.approx(5.963702, abs=1e-6)
    # The best mean return of a one-goal task over uniform layouts (-0.1 a move, +1 at pickup).
    assert (1 - 0.1 * DISTANCES[off_diagonal]).mean() == pytest.approx(0.403630, abs=1e-6)
    nearer, count = 0.0, 0
    for agent in range(N_FREE):
        pair = np.minimum.outer(DISTANCES[agent], DISTANCES[agent])
        valid = off_diagonal.copy()
        valid[agent, :] = valid[:, agent] = False
        nearer, count = nearer + pair[valid].sum(), count + valid.sum()
    assert nearer / count == pytest.approx(4.284234, abs=1e-6)


def test_shortest_path_values_choose_the_best_object():
    layout = np.array([[11, 12, 21, 88, 25, 77, 81]])
    value = shortest_path_values(layout, task_rewards("beige_square"))
    assert value[0, 0] == pytest.approx(1 - 0.1 * 5)  # (1, 1) to (2, 5): 5 moves
    value = shortest_path_values(layout, task_rewards("purple_circle|beige_square"))
    assert value[0, 0] == pytest.approx(1 - 0.1 * 1)


def test_bad_oracle_settings_are_refused():
    batch = layouts(1)
    with pytest.raises(ValueError, match="tau must be a finite number > 0, got 0"):
        soft_value_iteration(batch, task_rewards("purple_circle"), tau=0)
    with pytest.raises(ValueError, match=r"gamma must be in \(0, 1\], got 1.5"):
        soft_value_iteration(batch, task_rewards("purple_circle"), tau=0.1, gamma=1.5)
    with pytest.raises(ValueError, match="object_rewards must be 6 finite values"):
        soft_value_iteration(batch, [1.0, 2.0], tau=0.1)


def test_greedy_returns_equal_playing_the_policy_in_the_env():
    import gymnasium as gym

    import lab
    from lab.env.game import FREE_INDEX

    batch = layouts(30, seed=3)
    values = np.array([1.0, -1.0, -1.0, 0.4, -1.0, -1.0])
    # Half the layouts play the oracle's policy, half a random Q's, which often loops until the
    # step limit: both endings are scored.
    q = soft_value_iteration(batch, values, tau=0.1).q
    q[15:] = np.random.default_rng(4).normal(size=q[15:].shape)
    returns, steps, collected = greedy_returns(q, batch, values, step_cost=0.1, max_steps=20)
    assert (collected[:15] >= 0).all() and (collected[15:] == -1).sum() >= 5
    env = gym.make(lab.ENV_ID, max_steps=20)
    for i, layout in enumerate(batch):
        env.reset(options={"layout": layout})
        total, done, info = 0.0, False, {}
        while not done:
            action = int(q[i, FREE_INDEX[env.unwrapped.state[0]]].argmax())
            _, _, terminated, truncated, info = env.step(action)
            picked = info["collected"]
            total += values[list(lab.env.game.OBJECTS).index(picked)] if picked else -0.1
            done = terminated or truncated
        assert (steps[i], collected[i]) == (
            info["steps"],
            -1 if picked is None else list(lab.env.game.OBJECTS).index(picked),
        )
        assert returns[i] == pytest.approx(total, abs=1e-12)
