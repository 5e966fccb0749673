"""HOO, Hierarchical Optimistic Optimisation (Bubeck, Munos, Stoltz & Szepesvari 2011,
"X-armed bandits", JMLR 12, Sec. 3 and Fig. 1), over the unit box of weights.

The arm space is [0, 1]^d with d = n_skills - 1 (d = 1, the first skill's weight w, for two
skills), partitioned by a binary tree: the root is the whole box and a node's two children split
its cell in half along dimension ``depth mod d`` (left child the lower half). A point u of the
box becomes the weight vector ``stick_breaking(u)``; for two skills that is ``(w, 1 - w)``.
(For more skills the map is onto but not uniform: cells of equal volume in the box cover
unequal parts of the simplex; the smoothness v1, rho is then that of the reward as a function
of u.)

As in the paper, the tree starts as the root alone, its two children unplayed. Each round:

* from the root, go to the child with the larger B-value (an unplayed node has B = +inf)
  until reaching an unplayed node (or a played node at ``max_depth``): that node is H_t;
* play the midpoint of H_t's cell (the paper allows any point of it; PyXAB also uses the
  midpoint);
* every node on the path gets ``count += 1`` and the reward added to its mean; H_t joins the
  tree (its children become the new unplayed frontier) unless it is at ``max_depth``;
* ``U = mean + sqrt(2 ln H / count) + v1 * rho^depth`` and
  ``B = min(U, max(B_left, B_right))`` (``B = U`` for a node without played children) are
  recomputed along the played path only, from H_t up to the root.

Horizon: ``H = effective_horizon(n, horizon)`` after n rewards (see ``bandits._core``): the
given ``horizon`` while n <= horizon, otherwise the next power of two (anytime, the default).
While H is fixed, a node off the played path keeps its count, mean and subtree, hence its U and
B: updating the path alone gives exactly the values of the paper's whole-tree update, at
O(depth) a round. When H changes (O(log n) times) every node's U and B is recomputed once,
bottom-up: O(n) then, O(1) amortised. With ``horizon=T`` and T rounds this is the truncated HOO
with a known horizon (and PyXAB's ``T_HOO``, whose U uses ln of its ``rounds``); the paper's
anytime HOO uses ln n, which H(n) bounds within a factor 2 of n.

Ties between the two children's B-values follow the ``ties`` rule (the paper flips a fair coin;
PyXAB's scan picks the right child, ``ties="last"``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bandits._core import (
    Bandit,
    break_tie,
    check_int,
    check_real,
    effective_horizon,
    means_of,
    stick_breaking,
    tie_threshold,
)


class HOO(Bandit):
    """HOO over w in [0, 1]^(n_skills - 1). Parameters: ``v1 > 0`` (default 1.0), ``rho`` in
    (0, 1) (default 0.5; v1 = 1, rho = 1/2 suits a 1-Lipschitz mean reward on dyadic cells),
    ``horizon`` (None = anytime, or the planned number of rounds), ``max_depth`` (default 40:
    cells of width 2^-40 are never split), ``n_skills`` (default 2), ``ties``."""

    name = "hoo"

    def __init__(
        self,
        *,
        seed: int,
        v1: float = 1.0,
        rho: float = 0.5,
        horizon: int | None = None,
        max_depth: int = 40,
        n_skills: int = 2,
        ties: str = "random",
    ) -> None:
        super().__init__(seed=seed, n_skills=n_skills, ties=ties)
        self.v1 = check_real("v1", v1, low=0.0, low_open=True)
        self.rho = check_real("rho", rho, low=0.0, high=1.0, low_open=True, high_open=True)
        self.horizon = None if horizon is None else check_int("horizon", horizon, low=1)
        self.max_depth = check_int("max_depth", max_depth, low=1)
        self.dim = self.n_skills - 1
        self._smoothness = [self.v1 * self.rho**h for h in range(self.max_depth + 1)]
        self.params = {
            "v1": self.v1,
            "rho": self.rho,
            "horizon": self.horizon,
            "max_depth": self.max_depth,
            "n_skills": self.n_skills,
            "ties": self.ties,
        }
        # One entry per node; a node's children are ids left[i] and left[i] + 1 (-1: none).
        # Children always get larger ids than their parent.
        self._lo: list[list[float]] = [[0.0] * self.dim]
        self._hi: list[list[float]] = [[1.0] * self.dim]
        self._depth = [0]
        self._parent = [-1]
        self._left = [-1]
        self._count = [0]
        self._total = [0.0]
        self._u = [math.inf]
        self._b = [math.inf]
        self._log_h = 0.0
        self._expand(0)

    # -- the tree ------------------------------------------------------------------------

    def _expand(self, node: int) -> None:
        """Give ``node`` two unplayed children (halves along dimension depth mod d)."""
        k = self._depth[node] % self.dim
        lo, hi = self._lo[node], self._hi[node]
        mid = 0.5 * (lo[k] + hi[k])
        lower_hi, upper_lo = list(hi), list(lo)
        lower_hi[k] = upper_lo[k] = mid
        self._left[node] = len(self._depth)
        for child_lo, child_hi in ((list(lo), lower_hi), (upper_lo, list(hi))):
            self._lo.append(child_lo)
            self._hi.append(child_hi)
            self._depth.append(self._depth[node] + 1)
            self._parent.append(node)
            self._left.append(-1)
            self._count.append(0)
            self._total.append(0.0)
            self._u.append(math.inf)
            self._b.append(math.inf)

    def _refresh(self, node: int) -> None:
        """Recompute ``node``'s U (if played) and B from its count, mean and children."""
        n = self._count[node]
        if n:
            self._u[node] = (
                self._total[node] / n
                + math.sqrt(2.0 * self._log_h / n)
                + self._smoothness[self._depth[node]]
            )
        left = self._left[node]
        if left < 0:
            self._b[node] = self._u[node]
        else:
            self._b[node] = min(self._u[node], max(self._b[left], self._b[left + 1]))

    def _refresh_all(self) -> None:
        for node in range(len(self._depth) - 1, -1, -1):
            self._refresh(node)

    def _midpoint(self, node: int) -> list[float]:
        return [0.5 * (lo + hi) for lo, hi in zip(self._lo[node], self._hi[node], strict=True)]

    # -- the protocol --------------------------------------------------------------------

    def _choose(self, x: np.ndarray | None) -> int:
        node = 0
        while self._left[node] >= 0:
            left = self._left[node]
            bl, br = self._b[left], self._b[left + 1]
            threshold = tie_threshold(max(bl, br))
            if bl >= threshold and br >= threshold:
                node = left + break_tie(2, self._rng, self.ties)
            else:
                node = left if bl > br else left + 1
        return node

    def _weight_of(self, choice: int) -> np.ndarray:
        return stick_breaking(self._midpoint(choice))

    def _learn(self, choice: int, reward: float, x: np.ndarray | None) -> None:
        if self._left[choice] < 0 and self._depth[choice] < self.max_depth:
            self._expand(choice)
        path = []
        node = choice
        while node >= 0:
            self._count[node] += 1
            self._total[node] += reward
            path.append(node)
            node = self._parent[node]
        log_h = math.log(effective_horizon(self.t + 1, self.horizon))
        if log_h != self._log_h:
            self._log_h = log_h
            self._refresh_all()
        else:
            for node in path:
                self._refresh(node)

    # -- persistence ---------------------------------------------------------------------

    def _state(self) -> dict[str, Any]:
        return {
            "lo": [list(v) for v in self._lo],
            "hi": [list(v) for v in self._hi],
            "depth": list(self._depth),
            "parent": list(self._parent),
            "left": list(self._left),
            "count": list(self._count),
            "total": list(self._total),
        }

    def _load(self, state: dict[str, Any]) -> None:
        self._lo = [list(map(float, v)) for v in state["lo"]]
        self._hi = [list(map(float, v)) for v in state["hi"]]
        self._depth = list(state["depth"])
        self._parent = list(state["parent"])
        self._left = list(state["left"])
        self._count = list(state["count"])
        self._total = [float(v) for v in state["total"]]
        n = len(self._depth)
        self._u = [math.inf] * n
        self._b = [math.inf] * n
        self._log_h = math.log(effective_horizon(self.t, self.horizon)) if self.t else 0.0
        self._refresh_all()

    # -- introspection -------------------------------------------------------------------

    def info(self, context: Any = None) -> dict[str, np.ndarray]:
        """The tree, one row per node (ids 0..N-1, root 0, children after their parent):

        ``lo``, ``hi`` (N, d) cell corners (the cell is [lo, hi) per dimension; for two
        skills d = 1 and the interval is of the first skill's weight), ``depth`` (N,),
        ``parent`` (N,; -1 for the root), ``count`` (N,), ``mean`` (N,; NaN if unplayed),
        ``U`` and ``B`` (N,; +inf if unplayed).
        """
        self._check_context(context)
        count = np.array(self._count, dtype=np.int64)
        return {
            "lo": np.array(self._lo),
            "hi": np.array(self._hi),
            "depth": np.array(self._depth, dtype=np.int64),
            "parent": np.array(self._parent, dtype=np.int64),
            "count": count,
            "mean": means_of(np.array(self._total), count),
            "U": np.array(self._u),
            "B": np.array(self._b),
        }

    def best_weight(self, context: Any = None) -> np.ndarray:
        """Midpoint of the end of the most-visited path: from the root, go to the child with
        more plays (ties: higher mean, then the left child) while that child has been played;
        the weight of the last node's cell midpoint."""
        self._check_context(context)
        node = 0
        while self._left[node] >= 0:
            left = self._left[node]
            kids = [left, left + 1]
            if not any(self._count[k] for k in kids):
                break
            node = max(
                kids,
                key=lambda k: (self._count[k], self._total[k] / max(self._count[k], 1), -k),
            )
        return stick_breaking(self._midpoint(node))
