"""The paper's experiment: Table 1's parameter settings x the paper's seeds.

Table 1 gives each bandit five parameter settings; each runs Algorithm 1 once per seed.
Context-free bandits play the `paper` preset, contextual ones `paper-contextual`
(`lab.loop.preferences.preset_for`); on any other preset, the bandits that can play it.
"""

from __future__ import annotations

import math

import bandits
from lab.loop.preferences import Preference, preset_for
from lab.loop.specs import RunSpec

SQRT2, SQRT3 = math.sqrt(2.0), math.sqrt(3.0)
TABLE_1: dict[str, list[dict[str, float]]] = {
    "ucb": [{"alpha": a} for a in (0.0, 1.0, SQRT2, SQRT3, 2.0)],
    "softmax": [{"tau": t} for t in (0.1, 0.2, 0.3, 0.4, 0.5)],
    "exp3": [{"gamma": g} for g in (0.1, 0.2, 0.3, 0.4, 0.5)],
    "thompson": [{"mu0": m} for m in (0.1, 0.2, 0.3, 0.4, 0.5)],
    "zooming": [{"alpha": a} for a in (0.0, 1.0, SQRT2, SQRT3, 2.0)],
    "hoo": [
        {"v1": v1, "rho": rho}
        for v1, rho in ((0.2, 0.8), (0.4, 0.6), (0.5, 0.5), (0.7, 0.4), (0.9, 0.3))
    ],
    "linucb": [{"alpha": a} for a in (0.0, 1.0, SQRT2, SQRT3, 2.0)],
    "lints": [{"R": r} for r in (0.0, 0.01, 0.5, 1.0, SQRT2)],
}
"""The parameter settings of the paper's Table 1, five per bandit."""
PAPER_SEEDS = (0, 43, 51, 79, 101)
"""The seeds of the paper's runs."""


def bandits_for(preset: str, algorithms: tuple[str, ...]) -> tuple[str, ...]:
    """The bandits of `algorithms` that play `preset`: all of them for `paper` (each on its own
    paper preset), the contextual ones for a contextual preset, the others for any other."""
    if preset == "paper":
        return algorithms
    contextual = Preference(preset, 0).contextual
    return tuple(name for name in algorithms if (name in bandits.CONTEXTUAL) == contextual)


def table_1_specs(
    algorithms: tuple[str, ...], settings: int, seeds: tuple[int, ...], preset: str = "paper"
) -> list[RunSpec]:
    """The runs of Table 1: algorithm by algorithm, its first `settings` settings, seed by seed,
    on `preset` (`paper`: each bandit on its paper preset, `preset_for`)."""
    return [
        RunSpec(name, params, seed, preset_for(name) if preset == "paper" else preset)
        for name in bandits_for(preset, algorithms)
        for params in TABLE_1[name][:settings]
        for seed in seeds
    ]
