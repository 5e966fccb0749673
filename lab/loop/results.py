"""A run's final numbers (`RunResult`), the same whether taken from runs in memory (`lab sweep`)
or read back from a recording (`lab report`): the rows of the one results table."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import bandits
from lab.loop.preferences import Preference
from lab.record.reader import RecordedRun


def replicate_settings(config: dict[str, Any]) -> dict[str, Any]:
    """What else, beyond its preset, bandit and params, makes a run a replicate of another
    (runs differing only in seed are): its skills, their tau, the composition rule, the policy
    and its tau, the step limit, the truth's layouts and the planned iterations, as its /config
    has them (None if absent; a recording without a rule was composed by Eq. 9)."""
    source = config.get("skill_source") or {}
    return {
        "skills": source.get("source"),
        "skill_names": config.get("skills"),
        "tau": config.get("tau"),
        "compose": config.get("compose", "eq9"),
        "policy": config.get("policy"),
        "policy_tau": config.get("policy_tau"),
        "max_steps": config.get("max_steps"),
        "truth_layouts": config.get("truth_layouts"),
        "iterations": config.get("iterations"),
    }


def best_vector(config: dict[str, Any]) -> tuple[float, ...] | None:
    """The oracle's best weight vector of a run of more than two skills, from its /config."""
    vector = config.get("oracle", {}).get("best_weights")
    return tuple(float(w) for w in vector) if vector and len(vector) > 2 else None


def interval(config: dict[str, Any]) -> tuple[float, float] | None:
    """The oracle's interval of weights tied for best, as a run's /config holds it."""
    low_high = config.get("oracle", {}).get("best_interval")
    return (float(low_high[0]), float(low_high[1])) if low_high else None


def regret_rates(regret: np.ndarray) -> tuple[float, float]:
    """Regret per iteration over the first and over the last tenth of a cumulative series."""
    k = max(1, len(regret) // 10)
    before = regret[-1 - k] if len(regret) > k else 0.0
    return float(regret[k - 1] / k), float((regret[-1] - before) / k)


@dataclass(frozen=True)
class RunResult:
    """One run's setting and final numbers."""

    name: str
    bandit: str
    params: dict[str, Any]
    """the parameters the run was given (the bandit's others at their defaults)"""
    seed: int
    preset: str
    planned: int
    """iterations the run was configured for"""
    done: int
    """iterations it ran"""
    mean_reward: float
    """the running mean of R_1..R_t at its last iteration"""
    regret: float
    """cumulative regret against the oracle's best, at its last iteration"""
    regret_first: float
    """regret per iteration over its first tenth of iterations"""
    regret_last: float
    """regret per iteration over its last tenth"""
    estimate: float | None
    """the best-weight estimate w of the first skill (context-free presets only; HOO and
    Zooming: the end of the most-played path)"""
    mean_weight: float | None
    """the mean of the first skill's chosen weights, the paper's estimate (context-free only)"""
    best_weight: float | None
    """the oracle's best w: the midpoint of the weights tied for best (context-free only)"""
    best_interval: tuple[float, float] | None = None
    """the weights tied for best, [low, high] (`lab.loop.truth.BestWeights`)"""
    best_weights: tuple[float, ...] | None = None
    """more than two skills: the oracle's best weight vector, the centre of those tied"""
    replicates: dict[str, Any] = field(default_factory=dict)
    """`replicate_settings` of its configuration: runs that agree on it and on preset, bandit
    and params are replicates"""

    @classmethod
    def of_recording(cls, run: RecordedRun) -> RunResult:
        """The numbers of a run read back from its recording."""
        config = run.config
        if config["bandit"] not in bandits.NAMES:
            raise ValueError(f"{run.path}: unknown bandit {config['bandit']!r} in its /config")
        estimate, mean_weight = float(run.estimate[-1]), float(run.mean_weight[-1])
        try:
            contextual = Preference(config["preset"], int(config["seed"])).contextual
        except (ValueError, TypeError) as error:
            raise ValueError(f"{run.path}: {error}") from None
        first, last = regret_rates(run.regret)
        return cls(
            name=config["name"],
            bandit=config["bandit"],
            params=config.get("given_params", config["params"]),
            seed=int(config["seed"]),
            preset=config["preset"],
            planned=run.planned,
            done=run.done,
            mean_reward=float(run.mean_reward[-1]),
            regret=float(run.regret[-1]),
            regret_first=first,
            regret_last=last,
            estimate=None if contextual or math.isnan(estimate) else estimate,
            mean_weight=None if contextual or math.isnan(mean_weight) else mean_weight,
            best_weight=config.get("oracle", {}).get("best_weight"),
            best_interval=interval(config),
            best_weights=best_vector(config),
            replicates=replicate_settings(config),
        )

    def as_json(self) -> dict[str, Any]:
        """The run's entry in a sweep's results.json."""
        return {
            "name": self.name,
            "bandit": self.bandit,
            "params": self.params,
            "seed": self.seed,
            "preset": self.preset,
            "iterations": self.done,
            "mean_reward": self.mean_reward,
            "regret": self.regret,
            "estimate": self.estimate,
            "mean_weight": self.mean_weight,
            "best_weight": self.best_weight,
            "best_interval": self.best_interval,
            "best_weights": self.best_weights,
        }
