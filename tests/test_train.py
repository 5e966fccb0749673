"""Soft DQN from pixels: the soft target, the replay memory, seeding, and a short real training."""

import math

import gymnasium as gym
import numpy as np
import pytest
import torch

import lab
import skills
from lab.env.game import OBJECTS, random_layouts
from lab.env.vector import CollectVectorEnv
from lab.oracle.evaluate import play_greedy
from skills.replay import ReplayBuffer
from skills.train import Experience, soft_target

ANY_OBJECT = "|".join(OBJECTS)


def test_soft_target_is_the_kl_to_uniform_value():
    q = torch.tensor([[0.3, -0.2, 0.1, 0.0, 0.5]], dtype=torch.float64)
    tau = 0.2
    expected = tau * math.log(sum(math.exp(v / tau) for v in q[0].tolist()) / 5)
    assert soft_target(q, tau).item() == pytest.approx(expected, abs=1e-12)
    # A uniform Q has value Q itself: the KL to the uniform policy costs nothing there.
    assert soft_target(torch.full((1, 5), 0.7), tau).item() == pytest.approx(0.7)


def test_truncation_is_stored_as_a_bootstrapped_step_and_autoreset_steps_are_dropped():
    env = CollectVectorEnv(4, task=ANY_OBJECT, max_steps=1)
    experience = Experience(env, capacity=100, seed=0)
    layout = [11, 12, 21, 88, 25, 77, 81]  # the agent at (1, 1), nothing under it
    env.reset(options={"layout": layout})
    experience.state = env.state
    experience.step(np.array([0, 0, 0, 0]))  # truncated: max_steps = 1
    experience.step(np.array([1, 1, 1, 1]))  # the autoreset step: not a transition
    experience.step(np.array([4, 4, 4, 4]))  # truncated again, or a pickup where on an object
    memory = experience.memory
    assert memory.size == 8
    assert not memory.terminated[:4].any() and (memory.rewards[:4] == np.float32(-0.1)).all()
    assert np.array_equal(memory.observations[:4], np.tile(layout, (4, 1)))


def test_a_million_compact_transitions_fit_in_far_under_a_gigabyte():
    state = CollectVectorEnv(1).state
    memory = ReplayBuffer(1_000_000, state.shape[1:], state.dtype)
    assert memory.nbytes < 30e6  # 7 + 7 uint8 cells, an action, a reward, a flag
    frames = ReplayBuffer(1_000, (84, 84, 3), np.dtype(np.uint8))
    assert frames.nbytes > 40e6  # the same as frames: 1,000 of them already cost 42 MB


def test_replay_keeps_the_newest_transitions_when_full():
    memory = ReplayBuffer(3, (1,), np.dtype(np.int64))
    for i in range(5):
        one = np.array([i])
        memory.add(one[:, None], one, one, np.array([False]), one[:, None])
    assert memory.size == 3 and sorted(memory.actions.tolist()) == [2, 3, 4]


def short_settings(**changes) -> skills.TrainSettings:
    base = {"steps": 2_000, "envs": 16, "learning_starts": 1_000, "buffer_size": 10_000}
    base.update(updates_per_step=1.0)
    return skills.TrainSettings(**{**base, **changes})


def make_env(task: str, max_steps: int):
    return lambda n: gym.make_vec(lab.ENV_ID, num_envs=n, task=task, max_steps=max_steps)


def test_the_same_seed_gives_the_same_weights():
    def weights(seed):
        settings = short_settings(seed=seed)
        return skills.train(
            make_env("purple_circle", 50), settings, progress=False
        ).network.state_dict()

    first, again, other = weights(3), weights(3), weights(4)
    assert all(torch.equal(first[k], again[k]) for k in first)
    assert not all(torch.equal(first[k], other[k]) for k in first)


def test_bad_training_settings_are_refused():
    with pytest.raises(ValueError, match="tau must be > 0, got 0"):
        skills.TrainSettings(tau=0)
    with pytest.raises(ValueError, match="envs must be >= 1, got 0"):
        skills.TrainSettings(envs=0)


def test_a_short_training_learns_to_collect_better_than_random():
    """About 30 s of soft DQN on "collect any object" beats a random policy clearly.

    Measured on these 300 layouts with a 100-step limit: the random policy takes 58 steps on
    average (mean return -5.0), the trained one 18 (-0.85); the test asks for a 2.0 margin.
    """
    settings = short_settings(
        steps=40_000, envs=32, learning_starts=2_000, target_update=50, epsilon_fraction=0.5
    )
    skill = skills.train(make_env(ANY_OBJECT, 100), settings, {"task": ANY_OBJECT}, progress=False)
    layouts = random_layouts(np.random.default_rng(123), 300)
    trained, *_ = play_greedy(lambda f: skill.q(f).numpy(), layouts, ANY_OBJECT, max_steps=100)
    rng = np.random.default_rng(0)
    random_policy, *_ = play_greedy(
        lambda f: rng.random((len(f), 5)), layouts, ANY_OBJECT, max_steps=100
    )
    assert trained.mean() > random_policy.mean() + 2.0, (trained.mean(), random_policy.mean())
