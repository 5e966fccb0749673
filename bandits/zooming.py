"""The zooming algorithm (Kleinberg, Slivkins & Upfal 2008, "Multi-armed bandits in metric
spaces", Sec. 3; its Lipschitz-bandit form in Slivkins 2019, "Introduction to multi-armed
bandits", Sec. 4.3) over the first skill's weight w in [0, 1].

Active arms are points of [0, 1], each with ``n`` plays and a mean reward. Confidence radius
(the documented variant of KSU's sqrt(8 i / (2 + n)), i the phase):

    r = sqrt(alpha * ln H / (1 + n)),   H = effective_horizon(t, horizon)

at round t (``bandits._core``: the given horizon, else the next power of two >= t; KSU's
restart of each phase is not done: statistics are kept). Each round:

* activation: if the closed balls [x - c, x + c] of the active arms, ``c = max(r, min_radius)``,
  do not cover [0, 1], activate the midpoint of the longest uncovered interval (ties by the
  ``ties`` rule) and play it;
* otherwise play the active arm with the largest index ``mean + 2 r``.

``min_radius`` is the finest resolution: arms closer than it to an active arm are never
activated. It matters only for tiny ``alpha`` (with alpha = 0, in the paper's grid, the radii
are 0 and without it every round would activate a new point).

Only two skills (w -> (w, 1 - w)): covering a box of several weights by balls is not
implemented; use ``hoo`` for more skills.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bandits._core import (
    TIE_TOL,
    Bandit,
    argmax_tied,
    check_int,
    check_real,
    effective_horizon,
    means_of,
    most_pulled,
)


class Zooming(Bandit):
    """Zooming over w in [0, 1]. Parameters: ``alpha >= 0`` (default 1.0), ``horizon`` (None =
    anytime, or the planned number of rounds), ``min_radius`` in (0, 1] (default 0.01),
    ``n_skills`` (2 only), ``ties``."""

    name = "zooming"

    def __init__(
        self,
        *,
        seed: int,
        alpha: float = 1.0,
        horizon: int | None = None,
        min_radius: float = 0.01,
        n_skills: int = 2,
        ties: str = "random",
    ) -> None:
        if n_skills != 2:
            raise ValueError(
                f"zooming supports n_skills=2 only (w in [0, 1]); got n_skills={n_skills!r}; "
                "use hoo for more skills"
            )
        super().__init__(seed=seed, n_skills=n_skills, ties=ties)
        self.alpha = check_real("alpha", alpha, low=0.0)
        self.horizon = None if horizon is None else check_int("horizon", horizon, low=1)
        self.min_radius = check_real("min_radius", min_radius, low=0.0, high=1.0, low_open=True)
        self.params = {
            "alpha": self.alpha,
            "horizon": self.horizon,
            "min_radius": self.min_radius,
            "n_skills": self.n_skills,
            "ties": self.ties,
        }
        self.points = np.zeros(0)
        self.counts = np.zeros(0, dtype=np.int64)
        self.totals = np.zeros(0)

    @property
    def means(self) -> np.ndarray:
        """Mean reward per active arm, NaN if unplayed."""
        return means_of(self.totals, self.counts)

    def radii(self) -> np.ndarray:
        """Confidence radius of each active arm, for the round about to be played."""
        log_h = math.log(effective_horizon(self.t + 1, self.horizon))
        return np.sqrt(self.alpha * log_h / (1.0 + self.counts))

    def _uncovered_point(self, radii: np.ndarray) -> float | None:
        """Midpoint of the longest interval of [0, 1] the active arms' balls leave uncovered."""
        cover = np.maximum(radii, self.min_radius)
        order = np.argsort(self.points - cover, kind="stable")
        lefts = (self.points - cover)[order]
        reach = np.concatenate(([0.0], np.maximum.accumulate((self.points + cover)[order])))
        starts, ends = reach, np.append(lefts, 1.0)
        lengths = ends - starts
        if not np.any(lengths > TIE_TOL):
            return None
        gap = argmax_tied(lengths, self._rng, self.ties)
        return 0.5 * (starts[gap] + ends[gap])

    def _choose(self, x: np.ndarray | None) -> int:
        radii = self.radii()
        point = self._uncovered_point(radii)
        if point is not None:
            self.points = np.append(self.points, point)
            self.counts = np.append(self.counts, 0)
            self.totals = np.append(self.totals, 0.0)
            return self.points.size - 1
        index = np.where(self.counts > 0, self.means + 2.0 * radii, np.inf)
        return argmax_tied(index, self._rng, self.ties)

    def _weight_of(self, choice: int) -> np.ndarray:
        w = float(self.points[choice])
        return np.array([w, 1.0 - w])

    def _learn(self, choice: int, reward: float, x: np.ndarray | None) -> None:
        self.counts[choice] += 1
        self.totals[choice] += reward

    def _state(self) -> dict[str, Any]:
        return {
            "points": self.points.tolist(),
            "counts": self.counts.tolist(),
            "totals": self.totals.tolist(),
        }

    def _load(self, state: dict[str, Any]) -> None:
        self.points = np.array(state["points"], dtype=float)
        self.counts = np.array(state["counts"], dtype=np.int64)
        self.totals = np.array(state["totals"], dtype=float)

    def info(self, context: Any = None) -> dict[str, np.ndarray]:
        """Active arms in activation order: ``points`` (m,) (the first skill's weight),
        ``counts`` (m,), ``means`` (m,; NaN if unplayed), ``radii`` (m,; confidence radii)."""
        self._check_context(context)
        return {
            "points": self.points.copy(),
            "counts": self.counts.copy(),
            "means": self.means,
            "radii": self.radii(),
        }

    def best_weight(self, context: Any = None) -> np.ndarray:
        """The most-played active arm (ties: higher mean, then earlier activated); (0.5, 0.5)
        before any arm is active."""
        self._check_context(context)
        if not self.points.size:
            return np.array([0.5, 0.5])
        return self._weight_of(most_pulled(self.counts, self.means))
