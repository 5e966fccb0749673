"""The paper's experiment: Table 1's parameter settings x the paper's seeds.

Table 1 gives each bandit five parameter settings; each runs Algorithm 1 once per seed.
Context-free bandits play the `paper` preset, contextual ones `paper-contextual`
(`lab.loop.preferences.preset_for`).
"""

from __future__ import annotations

import math

from lab.loop.preferences import preset_for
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


def table_1_specs(
    algorithms: tuple[str, ...], settings: int, seeds: tuple[int, ...]
) -> list[RunSpec]:
    """The runs of Table 1: algorithm by algorithm, its first `settings` settings, seed by seed."""
    return [
        RunSpec(name, params, seed, preset_for(name))
        for name in algorithms
        for params in TABLE_1[name][:settings]
        for seed in seeds
    ]
