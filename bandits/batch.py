"""Many bandits advanced together: Algorithm 1's select and update for a whole sweep at once.

    batch = bandits.Batch(list_of_bandits)        # any algorithms, one n_skills
    w = batch.select(contexts)                   # [n_runs, n_skills]
    batch.update(w, rewards, contexts)           # rewards [n_runs]

``contexts`` is one entry per run (``None`` for a context-free bandit) or None for all. The
bandits are grouped by class (and array shapes); a group whose algorithm writes its maths over
rows (``bandits._rows``: ucb, softmax, exp3, thompson, linucb, lints) chooses and learns in
one numpy pass, the others (zooming, hoo) each by itself. Every run draws from its own
generator, in the order it would alone, and runs the same numpy code as a bandit alone (a batch
of one row), so each run's choices are exactly those of its bandit run by itself.

The bandits stay whole: ``t``, the pending selection, arrays, ``info``, ``best_weight`` and
``state_dict`` are theirs, kept in step (their arrays are views of the batch's rows). A bandit
that loads a state is restacked at the next call. Bad contexts, weights and rewards raise the
ValueError the bandit alone would, prefixed with the run's index.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from bandits._core import TIE_TOL, Bandit, check_reward
from bandits._rows import Rows


class _Group:
    """The runs (indices into the batch) of one class and array shapes, as rows."""

    def __init__(self, index: list[int], members: list[Bandit]) -> None:
        self.index = np.array(index)
        self.members = members
        self.cls = type(members[0])
        self.rows = Rows.stack(members)

    def current(self) -> Rows:
        """The rows, restacked if a member has replaced its arrays since."""
        if not self.rows.linked():
            self.rows = Rows.stack(self.members)
        return self.rows


class Batch:
    """Bandits (each with its own seed, parameters and state) advanced one round at a time."""

    def __init__(self, members: Sequence[Bandit]) -> None:
        self.members = list(members)
        if not self.members:
            raise ValueError("a batch needs at least one bandit; got none")
        for i, b in enumerate(self.members):
            if not isinstance(b, Bandit):
                raise ValueError(f"batch member {i} must be a bandit; got {b!r}")
        if len({id(b) for b in self.members}) != len(self.members):
            raise ValueError("a batch's bandits must be distinct objects; one is given twice")
        skills = sorted({b.n_skills for b in self.members})
        if len(skills) > 1:
            raise ValueError(f"a batch's bandits must have one n_skills; got {skills}")
        self.n_skills = skills[0]
        keyed: dict[Any, list[int]] = {}
        for i, b in enumerate(self.members):
            shapes = tuple(np.shape(getattr(b, name))[b.batch_grows :] for name in b.batch_arrays)
            keyed.setdefault((type(b), shapes), []).append(i)
        self.groups = [_Group(ix, [self.members[i] for i in ix]) for ix in keyed.values()]

    def __len__(self) -> int:
        return len(self.members)

    def select(self, contexts: Sequence[Any] | None = None) -> np.ndarray:
        """Every run's next weight vector, [n_runs, n_skills] (row i: ``members[i].select``)."""
        given = self._contexts_of(contexts)
        for i, b in enumerate(self.members):
            if b._pending is not None:
                _named(i, b, b._check_select)
        weights = np.empty((len(self.members), self.n_skills))
        for group, x in zip(self.groups, given, strict=True):
            rows = group.current()
            choices = group.cls._choose_rows(rows, x)
            chosen = group.cls._weights_rows(rows, choices)
            weights[group.index] = chosen
            for j, (b, choice) in enumerate(zip(group.members, choices.tolist(), strict=True)):
                b._pending = choice
                b._pending_w = chosen[j]
                b._pending_context = None if x is None else x[j]
        return weights

    def update(
        self, weights: Any, rewards: Sequence[Any], contexts: Sequence[Any] | None = None
    ) -> None:
        """Every run learns its reward for its pending selection (row i: ``members[i].update``).

        Everything is checked before any run learns: on a ValueError no bandit has changed.
        """
        given = self._contexts_of(contexts)
        n = len(self.members)
        w = _weights_of(weights, (n, self.n_skills))
        r = self._rewards_of(rewards)
        for group, x in zip(self.groups, given, strict=True):
            members = group.members
            pending = [b._pending_w for b in members]
            ok = all(p.shape == (self.n_skills,) for p in pending)
            ok = ok and bool(np.all(np.abs(w[group.index] - pending) <= TIE_TOL))
            if x is not None:
                ok = ok and np.array_equal(x, [b._pending_context for b in members])
            if not ok:
                for j, (i, b) in enumerate(zip(group.index, members, strict=True)):
                    _named(i, b, b._check_update, w[i], rewards[i], None if x is None else x[j])
            group.cls._check_rows(group.current(), r[group.index])
        for group, x in zip(self.groups, given, strict=True):
            choices = np.array([b._pending for b in group.members])
            group.cls._learn_rows(group.rows, choices, r[group.index], x)
            for b in group.members:
                b.t += 1
                b._pending = None
                b._pending_context = None

    def _rewards_of(self, rewards: Sequence[Any]) -> np.ndarray:
        """The rewards as floats; ValueError naming the run of one that is not a finite number."""
        n = len(self.members)
        if len(rewards) != n:
            raise ValueError(f"update() needs {n} rewards, one per run; got {len(rewards)}")
        floats = isinstance(rewards, np.ndarray) and rewards.dtype.kind == "f"
        if floats or all(type(r) is float for r in rewards):
            r = np.array(rewards, dtype=float)
            if r.shape == (n,) and np.all(np.isfinite(r)):
                return r
        return np.array(
            [_named(i, b, check_reward, rewards[i]) for i, b in enumerate(self.members)]
        )

    def _contexts_of(self, contexts: Sequence[Any] | None) -> list[np.ndarray | None]:
        """Per group: its runs' validated contexts stacked [runs, d], or None (context-free)."""
        n = len(self.members)
        if contexts is None:
            contexts = [None] * n
        elif len(contexts) != n:
            raise ValueError(f"{n} contexts are needed, one per run; got {len(contexts)}")
        given = []
        for group in self.groups:
            mine = [contexts[i] for i in group.index]
            if not group.cls.takes_context:
                if any(x is not None for x in mine):
                    for i, b in zip(group.index, group.members, strict=True):
                        _named(i, b, b._check_context, contexts[i])
                given.append(None)
                continue
            try:
                x = np.array(mine, dtype=float)
            except (TypeError, ValueError):
                x = None
            dim = group.members[0].context_dim
            if x is None or x.shape != (len(mine), dim) or not np.all(np.isfinite(x)):
                for i, b in zip(group.index, group.members, strict=True):
                    _named(i, b, b._check_context, contexts[i])
            given.append(x)
        return given


def _weights_of(weights: Any, shape: tuple[int, int]) -> np.ndarray:
    """``weights`` as a float array of ``shape``; ValueError naming it when it is not one."""
    try:
        w = np.asarray(weights, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"update() needs weights of shape {shape} (runs, skills); got {weights!r}"
        ) from None
    if w.shape != shape:
        raise ValueError(f"update() needs weights of shape {shape} (runs, skills); got {w.shape}")
    return w


def _named(i: int, bandit: Bandit, check: Any, *args: Any) -> Any:
    """``check(*args)``, its ValueError prefixed with the run it is about."""
    try:
        return check(*args)
    except ValueError as error:
        raise ValueError(f"run {i} ({bandit.name}): {error}") from None
