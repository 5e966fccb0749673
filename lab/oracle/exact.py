"""The exact oracle: entropy-regularised Q* of the collect game by soft value iteration.

For a fixed layout the game is a small deterministic MDP: the state is the agent's free cell (58),
the objects stay where they are until the first pickup, which ends the episode. Soft value
iteration with the uniform reference policy (KL form) solves it, for many layouts at once:

    Q(s, a) = r(s, a) + gamma * (1 - terminal(s, a)) * V(s'(s, a))
    V(s)    = tau * log( (1 / |A|) * sum_a exp(Q(s, a) / tau) )

with r = `step_reward` for every move and for a pickup on an empty cell, and r = the object's
reward for the (terminal) pickup of an object. For gamma = 1, giving the objects the composed
terminal rewards of Eq. 8, tau * log sum_i w_i exp(r_i / tau), yields exactly the Q of Eq. 9
over the base tasks' Q (`skills.compose`): the soft Bellman operator is linear in exp(Q / tau).

`shortest_path_values` is an independent check: the best return of a deterministic policy,
which soft values approach as tau -> 0.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lab.env.game import (
    FREE_CELLS,
    FREE_INDEX,
    N_ACTIONS,
    N_FREE,
    N_OBJECTS,
    NEXT_CELL,
    PICKUP,
    STEP_REWARD,
    episode_returns,
)

NEXT_FREE = FREE_INDEX[NEXT_CELL[FREE_CELLS]]
"""`NEXT_FREE[f, a]`: the free-cell index the agent reaches from free cell f by action a."""


def _distances() -> np.ndarray:
    dist = np.full((N_FREE, N_FREE), -1, dtype=np.int64)
    for source in range(N_FREE):
        dist[source, source] = 0
        queue = deque([source])
        while queue:
            here = queue.popleft()
            for there in NEXT_FREE[here, :PICKUP]:
                if dist[source, there] < 0:
                    dist[source, there] = dist[source, here] + 1
                    queue.append(there)
    return dist


DISTANCES = _distances()
"""`DISTANCES[f, g]`: the fewest moves from free cell f to free cell g."""


@dataclass(frozen=True)
class SoftQ:
    """The oracle's answer for L layouts: Q [L, 58, 5] and V [L, 58] over free cells."""

    q: np.ndarray
    v: np.ndarray
    iterations: int

    def at(self, layouts: np.ndarray) -> np.ndarray:
        """Q at each layout's agent cell [L, 5] (the layouts these values were computed for)."""
        layouts = np.atleast_2d(layouts)
        return self.q[np.arange(len(layouts)), FREE_INDEX[layouts[:, 0]]]


def _object_rewards(object_rewards: np.ndarray, n_layouts: int) -> np.ndarray:
    rewards = np.asarray(object_rewards, dtype=np.float64)
    shapes = ((N_OBJECTS,), (n_layouts, N_OBJECTS))
    if rewards.shape not in shapes or not np.isfinite(rewards).all():
        raise ValueError(
            f"object_rewards must be {N_OBJECTS} finite values, or [{n_layouts}, {N_OBJECTS}], "
            f"got shape {rewards.shape}"
        )
    return np.broadcast_to(rewards, (n_layouts, N_OBJECTS))


def _object_free_cells(layouts: np.ndarray) -> np.ndarray:
    layouts = np.atleast_2d(np.asarray(layouts))
    if layouts.ndim != 2 or layouts.shape[1] != 1 + N_OBJECTS:
        raise ValueError(f"layouts must be [L, {1 + N_OBJECTS}] board cells, got {layouts.shape}")
    return FREE_INDEX[layouts[:, 1:]]


def soft_value_iteration(
    layouts: np.ndarray,
    object_rewards: np.ndarray,
    tau: float,
    gamma: float = 1.0,
    step_reward: float = STEP_REWARD,
    tol: float = 1e-12,
    max_iterations: int = 1_000_000,
) -> SoftQ:
    """The exact soft Q of each layout's MDP, iterated until V changes by less than `tol`.

    Args:
        layouts: [L, 7] (or one [7]) board cells; the agent's cell (first) does not matter.
        object_rewards: the reward of picking up each object, [6] or per layout [L, 6].
        tau: the entropy temperature, > 0.
        gamma: the discount, in (0, 1].
        step_reward: the reward of every other step.
    """
    if not (np.isfinite(tau) and tau > 0):
        raise ValueError(f"tau must be a finite number > 0, got {tau!r}")
    if not 0 < gamma <= 1:
        raise ValueError(f"gamma must be in (0, 1], got {gamma!r}")
    objects = _object_free_cells(layouts)
    n = len(objects)
    rewards = np.full((n, N_FREE, N_ACTIONS), float(step_reward))
    continues = np.full((n, N_FREE, N_ACTIONS), float(gamma))
    rows = np.arange(n)[:, None]
    rewards[rows, objects, PICKUP] = _object_rewards(object_rewards, n)
    continues[rows, objects, PICKUP] = 0.0
    v = np.zeros((n, N_FREE))
    for iteration in range(1, max_iterations + 1):
        q = rewards + continues * v[:, NEXT_FREE]
        v_next = soft_value(q, tau)
        change = np.abs(v_next - v).max()
        v = v_next
        if change < tol:
            q = rewards + continues * v[:, NEXT_FREE]
            return SoftQ(q=q, v=soft_value(q, tau), iterations=iteration)
    raise RuntimeError(
        f"soft value iteration did not converge to {tol} in {max_iterations} iterations "
        f"(last change {change:.3g}); a larger tol or tau converges sooner"
    )


def soft_value(q: np.ndarray, tau: float) -> np.ndarray:
    """V = tau * log mean_a exp(Q / tau) over the last axis, computed stably."""
    top = q.max(axis=-1)
    total = np.exp((q - top[..., None]) / tau).sum(axis=-1)
    return top + tau * (np.log(total) - np.log(q.shape[-1]))


def shortest_path_values(
    layouts: np.ndarray, object_rewards: np.ndarray, step_reward: float = STEP_REWARD
) -> np.ndarray:
    """The best return from every free cell [L, 58] of a deterministic policy.

    Walking d moves to object k and picking it up returns r_k + d * step_reward.
    """
    objects = _object_free_cells(layouts)
    rewards = _object_rewards(object_rewards, len(objects))
    returns = rewards[:, None, :] + step_reward * DISTANCES[:, objects].transpose(1, 0, 2)
    return returns.max(axis=-1)


def greedy_returns(
    q: np.ndarray | Callable[[np.ndarray, np.ndarray], np.ndarray],
    layouts: np.ndarray,
    object_values: np.ndarray,
    step_cost: float = -STEP_REWARD,
    max_steps: int = 1000,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Play the greedy policy of `q` [L, 58, 5] from each layout's agent cell, exactly.

    `q` may instead be a function of (layout indices [k], free-cell indices [k]) giving their
    Q-values [k, 5]: it is asked only for the cells the policy visits. Scores each episode like
    the game: every step costs `step_cost`, except the pickup of object o, which gives
    `object_values[o]` instead; an episode still going after `max_steps` steps scores its step
    costs only. Ties between actions go to the lowest action index, as `np.argmax` breaks them.
    Returns (returns [L], steps [L], collected [L], -1 where none).
    """
    layouts = np.atleast_2d(layouts)
    objects = _object_free_cells(layouts)
    values = _object_rewards(object_values, len(layouts))
    q_at = q if callable(q) else lambda rows, cells: q[rows, cells]
    here = FREE_INDEX[layouts[:, 0]]
    action = np.zeros(len(layouts), dtype=np.int64)
    collected = np.full(len(layouts), -1)
    steps = np.full(len(layouts), max_steps)
    going = np.ones(len(layouts), dtype=bool)
    for step in range(1, max_steps + 1):
        playing = np.flatnonzero(going)
        action[playing] = np.asarray(q_at(playing, here[playing])).argmax(axis=-1)
        on = objects == here[:, None]
        picked = going & (action == PICKUP) & on.any(axis=1)
        collected[picked] = on[picked].argmax(axis=1)
        steps[picked] = step
        going &= ~picked
        if not going.any():
            break
        here = NEXT_FREE[here, action]
    return episode_returns(values, collected, steps, step_cost), steps, collected


def boltzmann_outcomes(
    q: np.ndarray, layouts: np.ndarray, tau: float, chunk: int = 256
) -> tuple[np.ndarray, np.ndarray]:
    """The Boltzmann policy of `q` [L, 58, 5] at temperature `tau`, pi(a|s) proportional to
    exp(Q(s, a) / tau), from each layout's agent cell, solved exactly as an absorbing Markov
    chain (no sampling): returns the probability of collecting each object [L, 6] and the
    expected number of steps [L] (the pickup's included).

    The 58 cells are the transient states; a move goes to its next cell, a pickup on an empty
    cell stays, a pickup on an object's cell is absorbed there. With T the transient part of
    the chain and y = e_start (I - T)^-1 the expected visits to each cell, E[steps] = sum(y)
    and P(object k) = y . pickup-probability at k's cell. The step limit is not applied: an
    episode that would run past it (probability e^(-steps / E[steps]), negligible where
    E[steps] is a few dozen) is scored as if it went on.
    """
    layouts = np.atleast_2d(layouts)
    objects = _object_free_cells(layouts)
    n = len(layouts)
    shares, steps = np.zeros((n, N_OBJECTS)), np.zeros(n)
    cells = np.arange(N_FREE)
    for start in range(0, n, chunk):
        part = slice(start, min(start + chunk, n))
        m = part.stop - part.start
        z = q[part] / tau
        pi = np.exp(z - z.max(axis=-1, keepdims=True))
        pi /= pi.sum(axis=-1, keepdims=True)  # [m, 58, 5]
        on = np.zeros((m, N_FREE, N_OBJECTS), dtype=bool)  # on[l, cell, k]: object k there
        on[np.arange(m)[:, None], objects[part], np.arange(N_OBJECTS)] = True
        absorbed = pi[..., PICKUP, None] * on  # [m, 58, 6]
        moves = np.zeros((m, N_FREE, N_FREE))
        for action in range(N_ACTIONS):
            stay = ~on.any(axis=-1) if action == PICKUP else np.ones((m, N_FREE), dtype=bool)
            moves[:, cells, NEXT_FREE[:, action]] += pi[..., action] * stay  # distinct cells
        here = FREE_INDEX[layouts[part, 0]]
        visits = np.linalg.solve(
            np.swapaxes(np.eye(N_FREE) - moves, 1, 2), np.eye(N_FREE)[here][..., None]
        )[..., 0]  # [m, 58]: expected visits from the start cell
        steps[part] = visits.sum(axis=1)
        shares[part] = np.einsum("ls,lsk->lk", visits, absorbed)
    return shares, steps
