"""Algorithm 1 written the plain way, as a reference: one run, one gymnasium env, one episode,
one env step and one forward pass per skill at a time (`play_run`).

It shares no code with `lab.loop.runs.Runs` beyond the parts it composes (bandits, the skills,
Eq. 9, the preference, the truth): the tests check that the batched `Runs` gives every run
exactly these returns and regrets, and `benchmarks/sweep_speed.py` times it as the baseline.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np

import bandits
import skills
from lab.env import ENV_ID
from lab.env.game import OBJECTS, episode_returns
from lab.loop.preferences import Preference
from lab.loop.sources import SkillSource
from lab.loop.specs import RunSpec
from lab.loop.truth import Truth
from lab.record.writer import RunRecording


def play_run(
    spec: RunSpec,
    source: SkillSource,
    truth: Truth,
    iterations: int,
    max_steps: int = 1000,
    recording: RunRecording | None = None,
    frames: Callable[[int], bool] = lambda t: False,
) -> tuple[list[float], list[float]]:
    """The run's return R_t and cumulative regret after each of `iterations` iterations; with a
    `recording`, its series and (on iterations `frames` names) its frames are logged there."""
    if truth.play.policy != "greedy":
        raise ValueError("the reference loop plays greedily; its truth must be the greedy one")
    rule = skills.composition(truth.play.rule)
    bandit = bandits.make(
        spec.bandit, seed=spec.seed, **{"n_skills": len(source.names), **spec.params}
    )
    preference = Preference(spec.preset, spec.seed)
    context_rng = np.random.default_rng([spec.seed, 1])
    env = gym.make(ENV_ID, task="|".join(source.names), max_steps=max_steps)
    obs, _ = env.reset(seed=spec.seed)
    returns, regrets, regret = [], [], 0.0
    for t in range(iterations):
        x = preference.context(context_rng)
        w = bandit.select(x)
        if t > 0:
            obs, _ = env.reset()
        if recording:
            recording.at(t)
        done, info = False, {}
        while not done:
            q = source.q(obs[None], env.unwrapped.state[None].astype(np.int64))
            action = int(rule(q, w[:, None], source.tau).argmax(axis=1)[0])
            if recording and frames(t):
                recording.frame(obs, action)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        source.forget()
        values = preference.values(x)
        picked = np.array([OBJECTS.index(info["collected"]) if info["collected"] else -1])
        steps = np.array([info["steps"]])
        ret = float(episode_returns(values[None], picked, steps, preference.step_cost)[0])
        bandit.update(w, ret, x)
        best = truth.best_mean_reward(values, preference.step_cost)
        regret += best - truth.mean_return(w, values, preference.step_cost)
        returns.append(ret)
        regrets.append(regret)
        if recording:
            estimate = bandit.best_weight(x)
            recording.iteration(w, ret, float(np.mean(returns)), regret, estimate)
    return returns, regrets
