"""The results table's paired comparisons: differences seed by seed, their confidence interval
(checked against Student's t computed here), the seeds a verdict needs, and settings whose runs
returned the same on every seed."""

import math

import numpy as np
import pytest

from lab.loop.results import RunResult
from lab.report.table import paired, paired_lines, settings_of, t_975

SEEDS = (0, 43, 51, 79, 101)
BASE = np.array([0.560, 0.571, 0.549, 0.566, 0.558])


def run(bandit: str, params: dict, seed: int, reward: float) -> RunResult:
    return RunResult(
        name=f"{bandit}-{seed}",
        bandit=bandit,
        params=params,
        seed=seed,
        preset="paper",
        planned=100,
        done=100,
        mean_reward=float(reward),
        regret=0.0,
        regret_first=0.0,
        regret_last=0.0,
        estimate=None,
        mean_weight=None,
        best_weight=None,
    )


def settings(rewards: dict[tuple[str, float], np.ndarray]):
    runs = [
        run(bandit, {"alpha": alpha}, seed, r)
        for (bandit, alpha), values in rewards.items()
        for seed, r in zip(SEEDS, values, strict=True)
    ]
    return {s.bandit: s for s in settings_of(runs)}, settings_of(runs)


def test_a_difference_is_measured_seed_by_seed():
    noise = np.array([0.001, -0.002, 0.0015, -0.0005, 0.0])
    by_bandit, _ = settings({("ucb", 1.0): BASE + 0.01 + noise, ("hoo", 1.0): BASE})
    found = paired(by_bandit["ucb"], by_bandit["hoo"])
    d = 0.01 + noise
    assert found.mean == pytest.approx(d.mean(), abs=1e-12)
    half = 2.776 * d.std(ddof=1) / math.sqrt(5)
    assert found.half_width == pytest.approx(half, rel=1e-3)
    assert found.shown and found.seeds == 5
    # Across seeds the two overlap (std 0.0075 each), but paired the difference is plain.
    assert BASE.std() > 0.01 / 2


def test_the_seeds_a_verdict_needs():
    assert t_975(4) == pytest.approx(2.776) and t_975(100) == 1.96
    by_bandit, _ = settings(
        {("ucb", 1.0): BASE + np.array([0.004, -0.003, 0.002, -0.001, 0.0]), ("hoo", 1.0): BASE}
    )
    found = paired(by_bandit["ucb"], by_bandit["hoo"])
    assert not found.shown
    n = found.seeds_needed()
    assert t_975(n - 1) * found.sd / math.sqrt(n) < abs(found.mean)
    assert t_975(n - 2) * found.sd / math.sqrt(n - 1) >= abs(found.mean)


def test_the_lines_name_the_best_and_the_twins():
    _, table = settings(
        {("ucb", 1.0): BASE, ("ucb", 2.0): BASE - 0.05, ("hoo", 1.0): BASE - 0.02,
         ("zooming", 0.0): BASE - 0.05}
    )  # fmt: skip
    text = "\n".join(paired_lines(table))
    assert "- zooming (alpha=0) minus hoo (—), the best continuous, paper: -0.0300" in text
    assert (
        "- hoo (—) minus ucb (alpha=1), the best of all, paper: -0.0200 [-0.0200, -0.0200]" in text
    )
    assert "ucb (alpha=1) minus" not in text  # the best of all is compared with no one
    assert "exactly the same on every seed" in text
    assert "- ucb (alpha=2), zooming (alpha=0) (paper, 5 seeds)" in text
