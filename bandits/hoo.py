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
O(depth) a round. The path's U-values are computed at once (over the runs of a batch, too:
``bandits.batch``) and its B-values one level at a time from the leaf up, ``B_k = min(U_k,
max(B_{k+1}, S_{k+1}))`` (S the off-path sibling's B), each level for every run at once. Each
node keeps the walk's decision (the child with the larger B, or a tie to break), refreshed with
its children's B, so the walk follows one pointer a level. When H changes (O(log n) times)
every node's U and B is recomputed once, bottom-up: O(n) then, O(1) amortised. With
``horizon=T`` and T rounds this is the truncated HOO with a known horizon (and PyXAB's
``T_HOO``, whose U uses ln of its ``rounds``); the paper's anytime HOO uses ln n, which H(n)
bounds within a factor 2 of n.

Ties between the two children's B-values follow the ``ties`` rule (the paper flips a fair coin;
PyXAB's scan picks the right child, ``ties="last"``).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from bandits._core import (
    Bandit,
    break_tie,
    check_int,
    check_real,
    effective_horizon,
    means_of,
    stick_breaking,
    tie_thresholds,
)
from bandits._rows import Rows

ROOM = 64
"""Nodes a new tree has room for before its arrays grow (they double)."""
SIBLINGS = np.array([0, 1])
"""A left child's id plus these: the two children."""


def decisions(b_left: np.ndarray, b_right: np.ndarray, left: np.ndarray) -> np.ndarray:
    """The walk's step at nodes whose children are ``left`` and ``left + 1``: the child with
    the larger B, or ``-left`` when the two tie (see ``TIE_TOL``)."""
    threshold = tie_thresholds(np.maximum(b_left, b_right))
    tied = (b_left >= threshold) & (b_right >= threshold)
    return np.where(tied, -left, np.where(b_left > b_right, left, left + 1))


class HOO(Bandit):
    """HOO over w in [0, 1]^(n_skills - 1). Parameters: ``v1 > 0`` (default 1.0), ``rho`` in
    (0, 1) (default 0.5; v1 = 1, rho = 1/2 suits a 1-Lipschitz mean reward on dyadic cells),
    ``horizon`` (None = anytime, or the planned number of rounds), ``max_depth`` (default 40:
    cells of width 2^-40 are never split), ``n_skills`` (default 2), ``ties``."""

    name = "hoo"
    batch_arrays = (
        "_count", "_total", "_u", "_b", "_smooth", "_lo", "_hi", "_depth", "_parent", "_left",
        "_next",
    )  # fmt: skip
    batch_grows = True
    batch_fill: ClassVar[dict[str, float]] = {  # spare room: unplayed nodes without children
        "_u": math.inf,
        "_b": math.inf,
        "_parent": -1,
        "_left": -1,
    }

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
        # One entry per node, in arrays with spare room (none holds a Python object: a garbage
        # collection never walks the tree); the first `_size` are the tree. A node's children
        # are ids left[i] and left[i] + 1 (-1: none), left ids odd. Children always get larger
        # ids than their parent. next[i] is the walk's step from node i: a child, -left[i] for
        # a tie between the two, 0 for no children.
        self._path: list[int] | None = None
        self._allot(1, [0], [0.0], [[0.0] * self.dim], [[1.0] * self.dim], [0], [-1], [-1])
        self._log_h = 0.0
        self._expand_rows(Rows.alone(self), [0], [0])

    # -- the tree ------------------------------------------------------------------------

    def _allot(
        self,
        size: int,
        count: list[int],
        total: list[float],
        lo: Any,
        hi: Any,
        depth: list[int],
        parent: list[int],
        left: list[int],
    ) -> None:
        """Fresh arrays for a tree of ``size`` nodes with these counts, reward totals, cells,
        depths, parents and left children (walk steps: 0, until refreshed)."""
        room = max(ROOM, 1 << (size + 2).bit_length())
        self._size = size
        self._lo = np.zeros((room, self.dim))
        self._hi = np.zeros((room, self.dim))
        self._lo[:size] = lo
        self._hi[:size] = hi
        self._count = np.zeros(room, dtype=np.int64)
        self._total = np.zeros(room)
        self._u = np.full(room, math.inf)
        self._b = np.full(room, math.inf)
        self._count[:size] = count
        self._total[:size] = total
        self._depth = np.zeros(room, dtype=np.int64)
        self._parent = np.full(room, -1, dtype=np.int64)
        self._left = np.full(room, -1, dtype=np.int64)
        self._next = np.zeros(room, dtype=np.int64)
        self._depth[:size] = depth
        self._parent[:size] = parent
        self._left[:size] = left
        self._smooth = np.zeros(room)
        self._smooth[:size] = np.array(self._smoothness)[self._depth[:size]]

    @classmethod
    def _expand_rows(cls, rows: Rows, which: list[int], nodes: list[int]) -> None:
        """Give node ``nodes[j]`` of row ``which[j]`` two unplayed children (halves along
        dimension depth mod d), every row at once; the arrays must have room for them (their
        spare room is unplayed: count 0, U = B = inf)."""
        r, node = np.array(which, dtype=np.int64), np.array(nodes, dtype=np.int64)
        depth = rows._depth[r, node]
        lefts, dims, smooth = [], [], []
        for i, h in zip(which, depth.tolist(), strict=True):
            b: HOO = rows.members[i]
            lefts.append(b._size)
            b._size += 2
            dims.append(h % b.dim)
            smooth.append(b._smoothness[h + 1])
        left, k = np.array(lefts, dtype=np.int64), np.array(dims, dtype=np.int64)
        rows._left[r, node] = left
        rows._next[r, node] = -left  # two unplayed children: B = +inf ties
        lo, hi = rows._lo, rows._hi
        kids = r[:, None], left[:, None] + SIBLINGS
        rows._depth[kids] = (depth + 1)[:, None]
        rows._parent[kids] = node[:, None]
        rows._smooth[kids] = np.array(smooth)[:, None]
        lo[kids] = lo[r, node][:, None]
        hi[kids] = hi[r, node][:, None]
        hi[r, left, k] = lo[r, left + 1, k] = 0.5 * (lo[r, node, k] + hi[r, node, k])

    def _refresh_all(self) -> None:
        """Recompute every node's U, B and walk step, bottom-up (children before parents)."""
        size = self._size
        count = self._count[:size]
        n = np.maximum(count, 1)
        bonus = self._total[:size] / n + np.sqrt(2.0 * self._log_h / n) + self._smooth[:size]
        u = np.where(count > 0, bonus, math.inf)
        b = u.copy()
        left = self._left[:size]
        depth = self._depth[:size]
        inner = np.flatnonzero(left >= 0)
        for h in range(int(depth.max()) - 1, -1, -1):
            nodes = inner[depth[inner] == h]
            kids = left[nodes]
            b[nodes] = np.minimum(u[nodes], np.maximum(b[kids], b[kids + 1]))
        self._u[:size] = u
        self._b[:size] = b
        self._next[:size] = 0
        kids = left[inner]
        self._next[inner] = decisions(b[kids], b[kids + 1], kids)

    def _path_to(self, node: int) -> list[int]:
        """The nodes from the root down to ``node``."""
        parent, path = memoryview(self._parent), []
        while node >= 0:
            path.append(node)
            node = parent[node]
        return path[::-1]

    # -- the protocol --------------------------------------------------------------------

    def _choose(self, x: np.ndarray | None) -> int:
        steps, node, path = memoryview(self._next), 0, [0]  # a Python int per read, fast
        while True:
            step = steps[node]
            if step > 0:
                node = step
            elif step < 0:
                node = -step + break_tie(2, self._rng, self.ties)
            else:
                break
            path.append(node)
        self._path = path
        return node

    def _weight_of(self, choice: int) -> np.ndarray:
        return self._weights_rows(Rows.alone(self), np.array([choice]))[0]

    @classmethod
    def _weights_rows(cls, rows: Rows, choices: np.ndarray) -> np.ndarray:
        """Each row's weights: the midpoint of its chosen node's cell, mapped onto the simplex."""
        at = np.arange(len(choices)), choices
        return stick_breaking(0.5 * (rows._lo[at] + rows._hi[at]))

    def _learn(self, choice: int, reward: float, x: np.ndarray | None) -> None:
        self._learn_rows(Rows.alone(self), np.array([choice]), np.array([reward]), None)

    @classmethod
    def _learn_rows(
        cls, rows: Rows, choices: np.ndarray, rewards: np.ndarray, x: np.ndarray | None
    ) -> None:
        members: list[HOO] = rows.members
        room = rows._count.shape[1]
        need = max(b._size for b in members) + 2
        if need > room:
            rows.regrow(max(need, 2 * room))
            room = rows._count.shape[1]
        paths, changed, log_h, grow, leaves = [], [], [], [], []
        for i, (b, choice) in enumerate(zip(members, choices.tolist(), strict=True)):
            path = b._path if b._path and b._path[-1] == choice else b._path_to(choice)
            b._path = None
            if b._left[choice] < 0 and b._depth[choice] < b.max_depth:
                grow.append(i)
                leaves.append(choice)
            paths.append(path)
            new = math.log(effective_horizon(b.t + 1, b.horizon))
            changed.append(new != b._log_h)
            b._log_h = new
            log_h.append(new)
        cls._expand_rows(rows, grow, leaves)
        cls._learn_paths(rows, paths, rewards, 2.0 * np.array(log_h), room)
        for b, full in zip(members, changed, strict=True):
            if full:
                b._refresh_all()

    @classmethod
    def _learn_paths(
        cls,
        rows: Rows,
        paths: list[list[int]],
        rewards: np.ndarray,
        two_log_h: np.ndarray,
        room: int,
    ) -> None:
        """Count the reward along each row's played path and refresh the path's U, B and walk
        steps, every row at once."""
        lengths = np.array([len(p) for p in paths])
        n_rows, longest = len(paths), int(lengths.max())
        # Short paths are padded with their leaf: at the leaf, min(U, max(U, S)) = U, so the
        # duplicates leave its B, and every B above it, as they are.
        node = np.array([p + p[-1:] * (longest - len(p)) for p in paths], dtype=np.int64)
        at = node + (np.arange(n_rows) * room)[:, None]
        real = np.arange(longest) < lengths[:, None]
        count, total = rows._count.reshape(-1), rows._total.reshape(-1)
        u_all, b_all = rows._u.reshape(-1), rows._b.reshape(-1)
        n = count[at] + 1
        summed = total[at] + rewards[:, None]
        count[at[real]] = n[real]
        total[at[real]] = summed[real]
        u = summed / n + np.sqrt(two_log_h[:, None] / n) + rows._smooth.reshape(-1)[at]
        left = node[:, 1:] % 2 == 1  # left children have odd ids, their siblings follow them
        s = b_all[at[:, 1:] + np.where(left, 1, -1)]  # the siblings' B
        b = u.copy()  # the leaf's B is its U: its children are unplayed, or it has none
        for k in range(longest - 2, -1, -1):
            np.minimum(u[:, k], np.maximum(b[:, k + 1], s[:, k]), out=b[:, k])
        u_all[at] = u
        b_all[at] = b
        b_left = np.where(left, b[:, 1:], s)
        b_right = np.where(left, s, b[:, 1:])
        kids = np.where(left, node[:, 1:], node[:, 1:] - 1)
        parents = real[:, 1:]  # the path's nodes above its leaf
        steps = decisions(b_left, b_right, kids)
        rows._next.reshape(-1)[at[:, :-1][parents]] = steps[parents]

    # -- persistence ---------------------------------------------------------------------

    def _state(self) -> dict[str, Any]:
        size = self._size
        return {
            "lo": self._lo[:size].tolist(),
            "hi": self._hi[:size].tolist(),
            "depth": self._depth[:size].tolist(),
            "parent": self._parent[:size].tolist(),
            "left": self._left[:size].tolist(),
            "count": self._count[:size].tolist(),
            "total": self._total[:size].tolist(),
        }

    def _load(self, state: dict[str, Any]) -> None:
        self._path = None
        size = len(state["depth"])
        lo, hi = np.array(state["lo"], dtype=float), np.array(state["hi"], dtype=float)
        total = [float(v) for v in state["total"]]
        for key in ("count", "depth", "parent", "left"):  # int arrays would truncate 3.4 to 3
            if not all(type(v) is int for v in state[key]):
                raise ValueError(f"state {key!r} must hold whole numbers")
        tree = (state["depth"], state["parent"], state["left"])
        self._allot(size, list(state["count"]), total, lo, hi, *tree)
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
        size = self._size
        count = self._count[:size].copy()
        return {
            "lo": self._lo[:size].copy(),
            "hi": self._hi[:size].copy(),
            "depth": self._depth[:size].copy(),
            "parent": self._parent[:size].copy(),
            "count": count,
            "mean": means_of(self._total[:size], count),
            "U": self._u[:size].copy(),
            "B": self._b[:size].copy(),
        }

    def best_weight(self, context: Any = None) -> np.ndarray:
        """Midpoint of the end of the most-visited path: from the root, go to the child with
        more plays (ties: higher mean, then the left child) while that child has been played;
        the weight of the last node's cell midpoint."""
        self._check_context(context)
        count, total, lefts = (memoryview(a) for a in (self._count, self._total, self._left))
        node = 0  # reads along one path only: O(depth), not O(nodes)
        while lefts[node] >= 0:
            left = lefts[node]
            kids = [left, left + 1]
            if not any(count[k] for k in kids):
                break
            node = max(kids, key=lambda k: (count[k], total[k] / max(count[k], 1), -k))
        return self._weight_of(node)
