"""The batched env equals N single envs seeded alike, bit for bit, autoresets included."""

import gymnasium as gym
import numpy as np
import pytest

import lab
from lab.env.vector import CollectVectorEnv

N = 8


def actions_favouring_pickup(rng: np.random.Generator, n: int) -> np.ndarray:
    """Random actions, half of them pickups, so that episodes end often by collecting."""
    return np.where(rng.random(n) < 0.5, 4, rng.integers(0, 4, n))


@pytest.mark.parametrize("task", ["purple_circle", "beige_square|blue_circle"])
def test_batched_equals_single_envs_across_resets_and_autoresets(task):
    vector = gym.make_vec(lab.ENV_ID, num_envs=N, task=task, max_steps=15)
    singles = [gym.make(lab.ENV_ID, task=task, max_steps=15) for _ in range(N)]
    obs, _ = vector.reset(seed=42)
    first = [env.reset(seed=42 + i)[0] for i, env in enumerate(singles)]
    assert np.array_equal(obs, np.stack(first))
    rng = np.random.default_rng(0)
    ended = np.zeros(N, dtype=bool)
    counts = {"terminated": 0, "truncated": 0}
    for _ in range(400):
        actions = actions_favouring_pickup(rng, N)
        obs, rewards, terminated, truncated, _ = vector.step(actions)
        for i, env in enumerate(singles):
            if ended[i]:  # NEXT_STEP autoreset: this step starts game i's next episode
                expected = (env.reset()[0], 0.0, False, False)
            else:
                expected = env.step(int(actions[i]))[:4]
            assert np.array_equal(obs[i], expected[0])
            assert (rewards[i], terminated[i], truncated[i]) == expected[1:]
            assert np.array_equal(vector.unwrapped.state[i], env.unwrapped.state)
        ended = terminated | truncated
        counts["terminated"] += terminated.sum()
        counts["truncated"] += truncated.sum()
        assert rewards.dtype == np.float64 and obs.dtype == np.uint8
    assert counts["terminated"] > 30 and counts["truncated"] > 30, counts


def test_autoreset_step_ignores_the_action_and_reports_a_fresh_episode():
    env = CollectVectorEnv(2, max_steps=1000)
    layout = [11, 12, 21, 88, 25, 77, 81]  # the purple circle lies east of the agent
    env.reset(seed=0, options={"layout": layout})
    env.step(np.array([1, 0]))
    _, rewards, terminated, _, info = env.step(np.array([4, 0]))
    assert rewards.tolist() == [1.0, -0.1] and terminated.tolist() == [True, False]
    assert info["collected"].tolist() == [0, -1] and info["steps"].tolist() == [2, 2]
    _, rewards, terminated, truncated, info = env.step(np.array([4, 0]))
    assert rewards.tolist() == [0.0, -0.1] and not terminated.any() and not truncated.any()
    assert info["steps"].tolist() == [0, 3] and info["collected"].tolist() == [-1, -1]
    assert env.state[0].tolist() != layout


def test_reset_mask_resets_only_the_masked_games():
    env = CollectVectorEnv(3)
    env.reset(seed=5)
    before = env.state
    env.step(np.array([1, 1, 1]))
    moved = env.state
    env.reset(seed=9, options={"reset_mask": np.array([False, True, False])})
    after = env.state
    assert np.array_equal(after[[0, 2]], moved[[0, 2]])
    single = gym.make(lab.ENV_ID)
    single.reset(seed=10)  # game 1 of seed 9 is seeded 9 + 1
    assert np.array_equal(after[1], single.unwrapped.state) and not np.array_equal(before, after)


def test_fixed_layouts_for_all_or_each_game():
    env = CollectVectorEnv(2)
    one = [11, 12, 21, 88, 25, 77, 81]
    env.reset(options={"layout": one})
    assert env.state.tolist() == [one, one]
    two = [one, [88, 12, 21, 11, 25, 77, 81]]
    env.reset(options={"layout": two})
    assert env.state.tolist() == two
    with pytest.raises(ValueError, match="one layout or 2"):
        env.reset(options={"layout": [one, one, one]})


def test_without_copy_frames_are_a_read_only_view():
    env = CollectVectorEnv(4, copy=False)
    obs, _ = env.reset(seed=0)
    assert not obs.flags.writeable
    first = obs.copy()
    env.step(np.zeros(4, dtype=np.int64))
    env.step(np.ones(4, dtype=np.int64))
    assert not np.array_equal(obs, first)  # the view follows the env


def test_bad_actions_and_settings_are_refused():
    env = CollectVectorEnv(2)
    env.reset(seed=0)
    for bad in (np.array([0, 5]), np.array([0]), np.array([0.0, 1.0])):
        with pytest.raises(ValueError, match="actions must be 2 ints in 0..4"):
            env.step(bad)
    with pytest.raises(ValueError, match="num_envs must be a whole number >= 1, got 0"):
        CollectVectorEnv(0)
    with pytest.raises(ValueError, match="seed must be an int or 2 seeds"):
        env.reset(seed=[1, 2, 3])


def test_make_vec_takes_gymnasiums_max_episode_steps():
    envs = gym.make_vec(lab.ENV_ID, num_envs=3, max_episode_steps=4)
    assert envs.unwrapped.max_steps == 4
    envs.reset(seed=0, options={"layout": [11, 12, 21, 88, 25, 77, 81]})
    for _ in range(3):
        assert not envs.step(np.zeros(3, dtype=np.int64))[3].any()
    assert envs.step(np.zeros(3, dtype=np.int64))[3].all()  # north into the wall, 4 steps
    assert CollectVectorEnv(2, max_steps=9, max_episode_steps=20).max_steps == 9


def test_info_carries_gymnasiums_key_masks():
    env = CollectVectorEnv(2)
    _, info = env.reset(
        options={"layout": [[11, 12, 21, 88, 25, 77, 81], [12, 11, 21, 88, 25, 77, 81]]}
    )
    assert info["_steps"].tolist() == [True, True] and info["_collected"].tolist() == [False] * 2
    _, _, terminated, _, info = env.step(np.array([4, 0]))  # a pickup on an empty cell
    assert terminated.tolist() == [False, False]
    _, _, terminated, _, info = env.step(np.array([1, 4]))  # game 0 steps onto the circle
    assert info["collected"].tolist() == [-1, -1] and info["_collected"].tolist() == [False] * 2
    _, _, terminated, _, info = env.step(np.array([4, 0]))
    assert terminated.tolist() == [True, False]
    assert info["_collected"].tolist() == [True, False] and info["collected"][0] == 0
    assert info["_steps"].all()


def test_step_takes_a_tensor_of_actions():
    torch = pytest.importorskip("torch")
    a, b = CollectVectorEnv(2), CollectVectorEnv(2)
    a.reset(seed=5)
    b.reset(seed=5)
    for actions in ([1, 2], [4, 3], [0, 0]):
        got, expected = a.step(torch.tensor(actions)), b.step(np.array(actions))
        assert all(np.array_equal(x, y) for x, y in zip(got[:4], expected[:4], strict=True))


def test_render_returns_the_current_frames():
    env = CollectVectorEnv(3, render_mode="rgb_array")
    obs, _ = env.reset(seed=1)
    assert np.array_equal(env.render(), obs) and env.render().shape == (3, 84, 84, 3)


def test_without_autoreset_an_ended_game_waits_for_its_reset():
    env = CollectVectorEnv(2, autoreset_mode=gym.vector.AutoresetMode.DISABLED)
    layout = [11, 12, 21, 88, 25, 77, 81]
    env.reset(seed=0, options={"layout": layout})
    env.step(np.array([1, 0]))
    _, _, terminated, _, _ = env.step(np.array([4, 0]))
    assert terminated.tolist() == [True, False]
    for _ in range(3):
        _, rewards, terminated, truncated, info = env.step(np.array([2, 2]))
        assert rewards[0] == 0.0 and not terminated[0] and not truncated[0]
        assert info["steps"][0] == 2 and env.state[0].tolist() == [12, *layout[1:]]
    env.reset(options={"reset_mask": np.array([True, False])})
    single = gym.make(lab.ENV_ID)
    single.reset(seed=0)  # the fixed layout drew nothing: this is game 0's first draw
    assert env.state[0].tolist() == single.unwrapped.state.tolist()
