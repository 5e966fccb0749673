"""Frames per second of `lab/Collect-v0`, single and batched, against Minigrid's pixel env.

    python benchmarks/env_throughput.py [--seconds 2]

Every env is stepped with uniformly random actions (resetting when an episode ends) for about
`--seconds` each, in this one process, so the ratios compare like with like on a shared machine.
Minigrid (`MiniGrid-Empty-8x8-v0` with `RGBImgObsWrapper`, from the `bench` extra) is the
baseline when installed. Goals on the 2-core machine: batched >= 200,000 frames/s at N = 256 and
>= 100x Minigrid; single env >= 20,000 steps/s.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import lab


def rate(step: Callable[[], int], seconds: float) -> float:
    """Frames per second of `step` (which returns the frames it made), timed for `seconds`."""
    step()
    frames, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        frames += step()
    return frames / elapsed


def single_env_stepper(env: gym.Env, seed: int) -> Callable[[], int]:
    env.reset(seed=seed)
    actions = iter(np.random.default_rng(seed).integers(0, env.action_space.n, 10**8).tolist())

    def step() -> int:
        for _ in range(1000):
            _, _, terminated, truncated, _ = env.step(next(actions))
            if terminated or truncated:
                env.reset()
        return 1000

    return step


def vector_env_stepper(n: int, copy: bool, seed: int) -> Callable[[], int]:
    env = gym.make_vec(lab.ENV_ID, num_envs=n, copy=copy)
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).integers(0, 5, (4096, n))
    count = iter(range(10**9))

    def step() -> int:
        env.step(actions[next(count) % len(actions)])
        return n

    return step


def minigrid_stepper(seed: int) -> Callable[[], int] | None:
    try:
        from minigrid.wrappers import RGBImgObsWrapper
    except ImportError:
        return None
    return single_env_stepper(RGBImgObsWrapper(gym.make("MiniGrid-Empty-8x8-v0")), seed)


def verdict(met: bool) -> str:
    return "met" if met else "MISSED"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="time per measurement")
    seconds = parser.parse_args().seconds
    single = rate(single_env_stepper(gym.make(lab.ENV_ID), 0), seconds)
    results = {"single env (gymnasium.make)": single}
    for n in (1, 64, 256):
        results[f"batched N={n}"] = rate(vector_env_stepper(n, True, 0), seconds)
    results["batched N=256, copy=False"] = rate(vector_env_stepper(256, False, 0), seconds)
    baseline = minigrid_stepper(0)
    minigrid = rate(baseline, seconds) if baseline else None
    if minigrid:
        results["Minigrid Empty-8x8 + RGBImgObsWrapper"] = minigrid
    for name, value in results.items():
        ratio = f"{value / minigrid:8.1f}x Minigrid" if minigrid else ""
        print(f"{name:40s} {value:12,.0f} frames/s {ratio}")
    batched = results["batched N=256"]
    print(f"goal batched N=256 >= 200,000 frames/s: {verdict(batched >= 2e5)}")
    if minigrid:
        print(f"goal batched N=256 >= 100x Minigrid: {verdict(batched >= 100 * minigrid)}")
    else:
        print("Minigrid not installed (pip install -e '.[bench]'): no baseline ratio")
    print(f"goal single env >= 20,000 steps/s: {verdict(single >= 2e4)}")


if __name__ == "__main__":
    main()
