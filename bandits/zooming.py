"""The zooming algorithm (Kleinberg, Slivkins & Upfal 2008, "Multi-armed bandits in metric
spaces", Sec. 3; its Lipschitz-bandit form in Slivkins 2019, "Introduction to multi-armed
bandits", Sec. 4.3) over the unit box of weights.

The arm space is [0, 1]^d with d = n_skills - 1, as for ``hoo``: a point u of the box becomes
the weight vector ``stick_breaking(u)`` (``bandits._core``; for two skills d = 1, u is the
first skill's weight w and the weights are ``(w, 1 - w)``). Distances are the sup-norm
``|u - v|_inf = max_k |u_k - v_k|`` (for d = 1, ``|u - v|``), so an arm's ball is a cube.

Active arms are points of the box, each with ``n`` plays and a mean reward. Confidence radius
(the documented variant of KSU's sqrt(8 i / (2 + n)), i the phase):

    r = sqrt(alpha * ln H / (1 + n)),   H = effective_horizon(t, horizon)

at round t (``bandits._core``: the given horizon, else the next power of two >= t; KSU's
restart of each phase is not done: statistics are kept). Each round, with ``c = max(r,
min_radius)`` per arm:

* activation (KSU's covering invariant: every arm lies in the ball of radius c of some active
  arm): if the balls do not cover the box, activate a point they leave uncovered and play it;
* otherwise play the active arm with the largest index ``mean + 2 r``.

Which uncovered point (the paper allows any):

* d = 1 (two skills), exactly: the midpoint of the longest interval of [0, 1] that the
  intervals [x - c, x + c] leave uncovered (ties by the ``ties`` rule);
* d >= 2, on a grid: the candidates are the centres of the ``side**d`` equal cubes of a regular
  grid of the box, ``side`` the largest odd number with ``side**d <= MAX_CANDIDATES``
  (20,000), so the box's centre (0.5, ..., 0.5) is one of them:

      n_skills   3      4      5      6      7      8      9      10
      d          2      3      4      5      6      7      8      9
      side       141    27     11     7      5      3      3      3
      spacing    0.0071 0.037  0.091  0.14   0.2    0.33   0.33   0.33
      candidates 19,881 19,683 14,641 16,807 15,625 2,187  6,561  19,683

  Every arm is a candidate, so the distance from a candidate to an arm is a whole number s of
  grid steps (s / side): the candidate is covered when ``s <= floor(c * side)``. If the balls
  cover every candidate, they cover the whole box up to half a step (every point of the box is
  within 1 / (2 side) of a candidate). Otherwise the uncovered candidate farthest from every
  active arm (the largest distance to its nearest arm; ties by the ``ties`` rule) is
  activated; the first arm is the box's centre, as the first arm for d = 1 is 0.5. This is
  KSU's zooming algorithm on the finite metric space (candidates, sup-norm), whose rule lets
  any uncovered arm be activated; arms finer than the grid's spacing are never tried.
  ``n_skills`` is at most 10: beyond, even 3 candidates a dimension exceed 20,000 (use
  ``hoo``).

``min_radius`` is the finest resolution: arms closer than it to an active arm are never
activated. It matters only for tiny ``alpha`` (with alpha = 0, in the paper's grid, the radii
are 0 and without it every round would activate a new point).

Cost (d >= 2): a round paints the m active arms' cubes onto a boolean grid of the candidates
(one numpy slice assignment per arm) and scans it, O(m) Python steps plus O(side**d) numpy
work; an activation updates each candidate's distance to its nearest arm, O(d side**d). At
T = 2,000 that is about 0.05 ms a round for 3 skills and 0.2 ms for 6 (HOO: 0.03 ms).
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
    stick_breaking,
)

MAX_CANDIDATES = 20_000
"""At most this many candidate points for d >= 2 (see the module docstring)."""

MAX_SKILLS = 10
"""The most skills zooming takes: 3**(MAX_SKILLS - 1) <= MAX_CANDIDATES < 3**MAX_SKILLS."""


def grid_side(dim: int) -> int:
    """Candidates per dimension for a box of ``2 <= dim <= MAX_SKILLS - 1`` dimensions: the
    largest odd number with ``side**dim <= MAX_CANDIDATES``."""
    side = 3
    while (side + 2) ** dim <= MAX_CANDIDATES:
        side += 2
    return side


class Zooming(Bandit):
    """Zooming over u in [0, 1]^(n_skills - 1), weights ``stick_breaking(u)``. Parameters:
    ``alpha >= 0`` (default 1.0), ``horizon`` (None = anytime, or the planned number of rounds),
    ``min_radius`` in (0, 1] (default 0.01), ``n_skills`` (2 to 10, default 2), ``ties``."""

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
        super().__init__(seed=seed, n_skills=n_skills, ties=ties)
        if self.n_skills > MAX_SKILLS:
            raise ValueError(
                f"zooming supports n_skills from 2 to {MAX_SKILLS} (its grid of candidate "
                f"points, 3 or more a dimension, must stay <= {MAX_CANDIDATES:,} points); "
                f"got n_skills={n_skills!r}; use hoo for more skills"
            )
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
        self.dim = self.n_skills - 1
        # Active arms, in activation order: points (m,) for d = 1, (m, d) for d >= 2.
        self.points = np.zeros(0 if self.dim == 1 else (0, self.dim))
        self.counts = np.zeros(0, dtype=np.int64)
        self.totals = np.zeros(0)
        if self.dim >= 2:
            self.side = grid_side(self.dim)
            # Candidate i is at steps[i] (grid steps a dimension, C order): u = (s + 0.5) / side.
            shape = (self.side,) * self.dim
            self._steps = np.indices(shape).reshape(self.dim, -1).T
            self.cells = np.zeros(0, dtype=np.int64)  # each arm's candidate index
            self._nearest = np.zeros(0, dtype=np.int64)  # steps to the nearest arm, per candidate
            self._reset_nearest()

    # -- activation ----------------------------------------------------------------------

    def _uncovered_point(self, cover: np.ndarray) -> float | None:
        """d = 1: midpoint of the longest interval of [0, 1] the balls leave uncovered."""
        order = np.argsort(self.points - cover, kind="stable")
        lefts = (self.points - cover)[order]
        reach = np.concatenate(([0.0], np.maximum.accumulate((self.points + cover)[order])))
        starts, ends = reach, np.append(lefts, 1.0)
        lengths = ends - starts
        if not np.any(lengths > TIE_TOL):
            return None
        gap = argmax_tied(lengths, self._rng, self.ties)
        return 0.5 * (starts[gap] + ends[gap])

    def _uncovered_cell(self, cover: np.ndarray) -> int | None:
        """d >= 2: the uncovered candidate farthest from every active arm (the centre first)."""
        if not self.cells.size:
            return self._steps.shape[0] // 2  # the centre: side is odd
        reach = np.floor(cover * self.side).astype(np.int64)[:, None]
        arms = self._steps[self.cells]
        lows, highs = np.maximum(arms - reach, 0).tolist(), (arms + reach + 1).tolist()
        covered = np.zeros((self.side,) * self.dim, dtype=bool)
        for low, high in zip(lows, highs, strict=True):
            covered[tuple(map(slice, low, high))] = True
        uncovered = np.flatnonzero(~covered.ravel())
        if not uncovered.size:
            return None
        farthest = argmax_tied(self._nearest[uncovered].astype(float), self._rng, self.ties)
        return int(uncovered[farthest])

    def _reset_nearest(self) -> None:
        """Recompute every candidate's distance (in steps) to its nearest active arm."""
        self._nearest = np.full(self._steps.shape[0], self.side, dtype=np.int64)
        for cell in self.cells:
            self._near(int(cell))

    def _near(self, cell: int) -> None:
        """Account for a new active arm at candidate ``cell`` in the nearest distances."""
        steps = np.abs(self._steps - self._steps[cell]).max(axis=1)
        np.minimum(self._nearest, steps, out=self._nearest)

    def _activate(self, point: float | np.ndarray) -> int:
        self.points = np.append(self.points, [point], axis=0)
        self.counts = np.append(self.counts, 0)
        self.totals = np.append(self.totals, 0.0)
        return self.points.shape[0] - 1

    # -- the protocol --------------------------------------------------------------------

    @property
    def means(self) -> np.ndarray:
        """Mean reward per active arm, NaN if unplayed."""
        return means_of(self.totals, self.counts)

    def radii(self) -> np.ndarray:
        """Confidence radius of each active arm, for the round about to be played."""
        log_h = math.log(effective_horizon(self.t + 1, self.horizon))
        return np.sqrt(self.alpha * log_h / (1.0 + self.counts))

    def _choose(self, x: np.ndarray | None) -> int:
        radii = self.radii()
        cover = np.maximum(radii, self.min_radius)
        if self.dim == 1:
            point = self._uncovered_point(cover)
            if point is not None:
                return self._activate(point)
        else:
            cell = self._uncovered_cell(cover)
            if cell is not None:
                self.cells = np.append(self.cells, cell)
                self._near(cell)
                return self._activate((self._steps[cell] + 0.5) / self.side)
        index = np.where(self.counts > 0, self.means + 2.0 * radii, np.inf)
        return argmax_tied(index, self._rng, self.ties)

    def _weight_of(self, choice: int) -> np.ndarray:
        return stick_breaking(np.atleast_1d(self.points[choice]).tolist())

    def _learn(self, choice: int, reward: float, x: np.ndarray | None) -> None:
        self.counts[choice] += 1
        self.totals[choice] += reward

    # -- persistence ---------------------------------------------------------------------

    def _state(self) -> dict[str, Any]:
        """d = 1: the arms' ``points``; d >= 2: their candidate indices ``cells``, one number
        per arm (whose point is ``(steps + 0.5) / side``): ``bandits.from_state_dict`` wants
        every entry shaped as a fresh bandit's, whose lists of (no) arms are flat."""
        arms = {"points": self.points.tolist()} if self.dim == 1 else {"cells": self.cells.tolist()}
        return {**arms, "counts": self.counts.tolist(), "totals": self.totals.tolist()}

    def _load(self, state: dict[str, Any]) -> None:
        self.counts = np.array(state["counts"], dtype=np.int64)
        self.totals = np.array(state["totals"], dtype=float)
        if self.dim == 1:
            self.points = np.array(state["points"], dtype=float)
            return
        cells = np.array(state["cells"], dtype=float).reshape(-1)
        n = self._steps.shape[0]
        if np.any((cells != np.round(cells)) | (cells < 0) | (cells >= n)):
            raise ValueError(
                f"zooming state 'cells' must be candidate indices 0 to {n - 1}; "
                f"got {state['cells']!r}"
            )
        self.cells = cells.astype(np.int64)
        self.points = (self._steps[self.cells] + 0.5) / self.side
        self._reset_nearest()

    # -- introspection -------------------------------------------------------------------

    def info(self, context: Any = None) -> dict[str, np.ndarray]:
        """Active arms in activation order: ``points`` (m,) for two skills (the first skill's
        weight), else (m, n_skills - 1) (box points u, weights ``stick_breaking(u)``);
        ``counts`` (m,), ``means`` (m,; NaN if unplayed), ``radii`` (m,; confidence radii)."""
        self._check_context(context)
        return {
            "points": self.points.copy(),
            "counts": self.counts.copy(),
            "means": self.means,
            "radii": self.radii(),
        }

    def best_weight(self, context: Any = None) -> np.ndarray:
        """The weights of the most-played active arm (ties: higher mean, then earlier
        activated); before any arm is active, of the box's centre ((0.5, 0.5) for two
        skills), the first arm activated."""
        self._check_context(context)
        if not self.counts.size:
            return stick_breaking([0.5] * self.dim)
        return self._weight_of(most_pulled(self.counts, self.means))
