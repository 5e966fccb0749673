"""The truth about the skills a run composes: mu(w), the exact expected return of weight w.

`Truth` takes the value maps of `n_layouts` fixed random layouts once (`SkillSource.maps`), and
for any weight w plays the composed greedy policy on all of them exactly
(`lab.oracle.greedy_returns`), which gives the probability of collecting each object and the
mean episode length. The expected return under any object values v is then linear in v:

    mu(w; v) = sum_o P_w(o) (v(o) + c) - c E_w[steps]

so a context's mu(w, x) costs one dot product once P_w is known.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable

import numpy as np

import skills
from lab.env.game import N_OBJECTS, random_layouts
from lab.loop.sources import SkillSource
from lab.oracle.exact import greedy_returns

GRID = np.round(np.linspace(0.0, 1.0, 101), 2)
"""The weights w of the first skill at which the truth is tabulated: 0, 0.01, ..., 1."""
TRUTH_SEED = 2026
WEIGHTS_AT_ONCE = 8
"""Weights `Truth.prepare` plays in one batched pass."""


def weight_key(w: float) -> float:
    """A weight as the outcome table keys it (w and a float-noise copy of it share a row)."""
    return round(float(w), 12)


class Truth:
    """mu(w) for two skills, exactly, over `n_layouts` fixed random layouts; see the module doc.

    `say` hears a line when the value maps are computed, the start-up's long part (several
    seconds with learned skills).
    """

    def __init__(
        self,
        source: SkillSource,
        n_layouts: int = 1000,
        max_steps: int = 1000,
        say: Callable[[str], None] = lambda line: None,
    ) -> None:
        if len(source.names) != 2:
            raise ValueError(f"runs compose two skills, got {len(source.names)}: {source.names}")
        self.layouts = random_layouts(np.random.default_rng(TRUTH_SEED), n_layouts)
        say(f"the oracle's truth: value maps of {n_layouts} layouts ...")
        start = time.monotonic()
        self.maps = source.maps(self.layouts)
        say(f"the oracle's truth: ready in {time.monotonic() - start:.1f} s")
        self.tau, self.max_steps = source.tau, max_steps
        self._outcomes: dict[float, tuple[np.ndarray, float]] = {}
        self._grid: tuple[np.ndarray, np.ndarray] | None = None

    def outcomes(self, w: float) -> tuple[np.ndarray, float]:
        """P(collect object o) [6] and E[steps] of the composed greedy policy at weight w."""
        key = weight_key(w)
        if key not in self._outcomes:
            self.prepare([key])
        return self._outcomes[key]

    def prepare(self, weights: Iterable[float]) -> None:
        """Play every weight not seen yet on all layouts, WEIGHTS_AT_ONCE weights a batched
        pass (all of `GRID` at once would hold 101 composed Q tables: 230 MB for 1,000
        layouts)."""
        new = sorted({weight_key(w) for w in weights} - self._outcomes.keys())
        n = len(self.layouts)
        for start in range(0, len(new), WEIGHTS_AT_ONCE):
            chunk = new[start : start + WEIGHTS_AT_ONCE]
            q = np.concatenate([skills.compose(self.maps, [w, 1.0 - w], self.tau) for w in chunk])
            _, steps, collected = greedy_returns(
                q,
                np.tile(self.layouts, (len(chunk), 1)),
                np.zeros(N_OBJECTS),
                max_steps=self.max_steps,
            )
            for k, w in enumerate(chunk):
                got, took = collected[k * n : (k + 1) * n], steps[k * n : (k + 1) * n]
                share = np.bincount(got[got >= 0], minlength=N_OBJECTS) / n
                self._outcomes[w] = share, float(took.mean())

    def mean_return(self, w: float, values: np.ndarray, step_cost: float) -> float:
        share, steps = self.outcomes(w)
        return float(share @ (values + step_cost) - step_cost * steps)

    def curve(self, values: np.ndarray, step_cost: float) -> np.ndarray:
        """mu at every weight of `GRID`: one product with the tabulated outcomes."""
        if self._grid is None:
            self.prepare(GRID)
            table = [self._outcomes[weight_key(w)] for w in GRID]
            self._grid = np.stack([share for share, _ in table]), np.array([s for _, s in table])
        shares, steps = self._grid
        return shares @ (np.asarray(values) + step_cost) - step_cost * steps

    def best(self, values: np.ndarray, step_cost: float) -> tuple[float, float]:
        """The best weight on `GRID` and its expected return."""
        mu = self.curve(values, step_cost)
        return float(GRID[mu.argmax()]), float(mu.max())
