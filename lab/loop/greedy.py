"""The greedy policy of composed skills, played exactly on the truth's layouts (`Greedy`): the
episodes `lab.oracle.greedy_returns` plays on the rule's composition (`skills.compose`,
`skills.max_weighted`) of the value maps, bit for bit, in a fraction of its time.

- The weights are checked and normalised once for all the games that play them (as
  `skills.compose` does it column by column: the same numbers), their logarithms taken once.
- The composition repeats the rule's arithmetic operation by operation (the same dtypes and
  roundings, the same order of sums) without checking again, `COMPOSED_AT_ONCE` games at a time
  (their temporaries stay in the processor's cache), each action's values side by side; for
  two skills of Eq. 9 the one on top adds exp(0) = 1 exactly, so one exp is taken, not two.
- The greedy action is the first of the largest composed values, as `np.argmax` takes it.
- A game that comes back to a cell it stood on is in a cycle it never leaves (its objects and
  weights stay put, and its action is a function of its cell): it ends there, scored as the
  step limit would end it (no object, `max_steps` steps). Finished games leave the arrays.

A chunk whose composed values are not all finite (a skill's Q of inf or nan) is composed by
the public rule instead, so that those games agree too. At each step the value maps compute
the cells of all the games still going at once, as `greedy_returns` asks its callable for
them: a learned skill's cells are computed in the same batches, to the same bits.
"""

from __future__ import annotations

import numpy as np

import skills
from lab.env.game import FREE_INDEX, N_ACTIONS, N_FREE, N_OBJECTS, PICKUP
from lab.loop.value_maps import ValueMaps
from lab.oracle.exact import NEXT_FREE
from skills.compose import check_weights

COMPOSED_AT_ONCE = 16_384
"""Games whose actions are composed together (more spill the temporaries out of the cache)."""
CELL_BITS = np.left_shift(np.uint64(1), np.arange(N_FREE, dtype=np.uint64))
"""Each free cell's bit in a game's set of cells stood on."""
NEXT = NEXT_FREE.reshape(-1)
"""`NEXT[5 * f + a]`: the free cell reached from free cell f by action a."""


class Greedy:
    """The greedy games of the composition by `rule` (a name of `skills.RULES`) at `tau` (a
    float) of the skills' value maps `maps`, on its layouts, cut short at `max_steps`."""

    def __init__(self, maps: ValueMaps, rule: str, tau: float, max_steps: int) -> None:
        self.maps, self.rule, self.tau, self.max_steps = maps, rule, tau, max_steps
        layouts = maps.layouts
        objects = np.full((len(layouts), N_FREE), -1, dtype=np.int8)
        objects[np.arange(len(layouts))[:, None], FREE_INDEX[layouts[:, 1:]]] = range(N_OBJECTS)
        self.objects = objects.reshape(-1)
        """the object on each (layout, cell), at layout * 58 + cell; -1: none"""
        self.starts = FREE_INDEX[layouts[:, 0]]

    def outcomes(self, ws: np.ndarray, part: slice) -> tuple[np.ndarray, np.ndarray]:
        """The episodes of each weight vector of `ws` [K, n_skills] on each layout of `part`
        (a range of the layouts, m of them): game g plays ws[g // m] on layout
        part.start + g % m. Returns (steps [K * m], the object collected [K * m], -1 where
        none), as `lab.oracle.greedy_returns` gives them for the composed Q."""
        m = part.stop - part.start
        compose = Composed(ws, self.rule, self.tau)
        steps = np.full(len(ws) * m, self.max_steps)
        collected = np.full(len(ws) * m, -1)
        game = np.arange(len(ws) * m)
        weight, layout = np.divmod(game, m)
        layout += part.start
        base = layout * N_FREE
        here = self.starts[layout]
        seen = np.zeros(len(game), dtype=np.uint64)
        for step in range(1, self.max_steps + 1):
            bit = CELL_BITS[here]
            looping = (seen & bit) != 0  # a cell stood on before: a cycle, never ended
            seen |= bit
            cell = base + here
            self.maps.compute(cell)
            action = np.empty(len(cell), dtype=np.int64)
            for start in range(0, len(cell), COMPOSED_AT_ONCE):
                chunk = slice(start, start + COMPOSED_AT_ONCE)
                action[chunk] = compose.actions(self.maps.gather(cell[chunk]), weight[chunk])
            picking = np.flatnonzero(action == PICKUP)
            found = self.objects[cell[picking]]
            ended = picking[found >= 0]
            steps[game[ended]] = step
            collected[game[ended]] = found[found >= 0]
            if len(ended) or looping.any():
                going = ~looping
                going[ended] = False
                game, weight, base, here, seen, action = (
                    a[going] for a in (game, weight, base, here, seen, action)
                )
                if not len(game):
                    break
            here = NEXT[here * N_ACTIONS + action]
        return steps, collected


def totals(steps: np.ndarray, collected: np.ndarray, n_weights: int) -> np.ndarray:
    """The sums over a part's layouts [K, 7] of the outcomes of `Greedy.outcomes` for
    `n_weights` weights: how many games of each weight collected each object, then their
    steps (integers: exact)."""
    m = len(steps) // n_weights
    picked = collected >= 0
    weight = np.arange(len(steps))[picked] // m
    counts = np.bincount(weight * N_OBJECTS + collected[picked], minlength=n_weights * N_OBJECTS)
    sums = np.empty((n_weights, N_OBJECTS + 1))
    sums[:, :N_OBJECTS] = counts.reshape(n_weights, N_OBJECTS)
    sums[:, N_OBJECTS] = steps.reshape(n_weights, m).sum(axis=1)
    return sums


class Composed:
    """The greedy actions of the composition of weights `ws` [K, n_skills] by `rule` (a name
    of `skills.RULES`) at `tau`: the `np.argmax` of `skills.composition(rule)(q, w, tau)`,
    computed as it computes it."""

    def __init__(self, ws: np.ndarray, rule: str, tau: float) -> None:
        self.ws, self.rule, self.tau = ws, rule, tau
        self.weights = check_weights(ws.T, ws.shape[1])  # [n_skills, K]
        with np.errstate(divide="ignore"):
            self.log_weights = np.log(self.weights)

    def actions(self, q: np.ndarray, weight: np.ndarray) -> np.ndarray:
        """The greedy action [k] of games playing weights ws[weight] [k] at Q-values
        q [n_skills, k, 5]."""
        by_action = q.transpose(0, 2, 1)  # [n_skills, 5, k]
        if self.rule == "eq9":
            composed = self._eq9(by_action, np.take(self.log_weights, weight, axis=1)[:, None])
        else:
            w = np.take(self.weights, weight, axis=1)[:, None]
            scaled = np.empty(by_action.shape)
            np.multiply(w, by_action, out=scaled)
            composed = scaled.max(axis=0).astype(q.dtype, copy=False)
        if not np.isfinite(composed).all():
            composed = skills.composition(self.rule)(q, self.ws[weight].T, self.tau)
            return np.asarray(composed).argmax(axis=-1)
        return first_max(composed)

    def _eq9(self, q: np.ndarray, log_w: np.ndarray) -> np.ndarray:
        """Eq. 9 [5, k] of Q-values `q` [n, 5, k] and log-weights `log_w` [n, 1, k], as
        `skills.compose` computes it."""
        z = np.empty(q.shape, q.dtype)
        np.divide(q, self.tau, out=z)
        np.add(z, log_w, out=z, dtype=np.float64, casting="same_kind")
        if len(z) == 2:
            top = np.maximum(z[0], z[1])
            total = np.minimum(z[0], z[1])
            total -= top
            np.exp(total, out=total)
            total += 1  # the skill on top: exp(0)
        else:
            top = z.max(axis=0)
            z -= top
            np.exp(z, out=z)
            total = z.sum(axis=0)
        np.log(total, out=total)
        total += top
        return self.tau * total


def first_max(by_action: np.ndarray) -> np.ndarray:
    """The index of the first largest of each column of finite values [5, k], as `np.argmax`
    gives it along the actions."""
    top = np.maximum(by_action[0], by_action[1])
    for row in by_action[2:]:
        np.maximum(top, row, out=top)
    first = np.zeros(len(top), dtype=np.int64)
    found = by_action[0] == top
    for row in by_action[1:]:
        first += ~found
        found |= row == top
    return first
