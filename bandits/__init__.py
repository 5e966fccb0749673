"""The eight bandit algorithms of the paper behind one interface (numpy only).

    b = bandits.make("hoo", seed=0, v1=0.2, rho=0.8)
    w = b.select()                  # np.ndarray (n_skills,), w >= 0, sum 1
    b.update(w, reward)             # select and update strictly alternate
    b.state_dict() / b.load_state_dict(d)   # plain JSON; resuming gives identical choices

Families (``FINITE``, ``CONTINUOUS``, ``CONTEXTUAL``):

* finite, over discretised weights (``bandits.arms``): ``ucb`` (Eq. 10), ``softmax``
  (Eq. 11), ``exp3`` (Eq. 12), ``thompson`` (Gaussian);
* continuous, over w in [0, 1]: ``zooming`` (Kleinberg, Slivkins & Upfal), ``hoo`` (Bubeck,
  Munos, Stoltz & Szepesvari);
* contextual, over discretised weights: ``linucb`` (Eq. 13, 14), ``lints`` (Agrawal & Goyal);
  ``select(context)`` and ``update(w, reward, context)`` take the same context vector.

Every bandit also has ``info(context=None)`` (plain arrays for recording: counts and means,
the HOO tree, Zooming's active arms, per-arm linear estimates) and ``best_weight(context=None)``
(the best-weight estimate); neither consumes randomness. Bad parameters, contexts, weights and
rewards raise ValueError naming the value.

``bandits.Batch(list_of_bandits)`` advances many bandits together (``batch.select(contexts)``
-> weights [n_runs, n_skills], ``batch.update(weights, rewards, contexts)``), each run's
choices exactly those of its bandit alone (``bandits.batch``).
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np

from bandits._core import TIE_RULES, TIE_TOL, Bandit, unpacked
from bandits.batch import Batch
from bandits.exp3 import Exp3
from bandits.hoo import HOO
from bandits.linear import LinTS, LinUCB
from bandits.softmax import Softmax
from bandits.thompson import Thompson
from bandits.ucb import UCB
from bandits.zooming import Zooming

__all__ = [
    "CONTEXTUAL",
    "CONTINUOUS",
    "FINITE",
    "HOO",
    "NAMES",
    "STATE_KEYS",
    "TIE_RULES",
    "TIE_TOL",
    "UCB",
    "Bandit",
    "Batch",
    "Exp3",
    "LinTS",
    "LinUCB",
    "Softmax",
    "Thompson",
    "Zooming",
    "defaults",
    "from_state_dict",
    "make",
]

_CLASSES: dict[str, type[Bandit]] = {
    cls.name: cls for cls in (UCB, Softmax, Exp3, Thompson, Zooming, HOO, LinUCB, LinTS)
}
NAMES: tuple[str, ...] = tuple(_CLASSES)
"""Valid names for ``make``, in the paper's order."""
FINITE: tuple[str, ...] = ("ucb", "softmax", "exp3", "thompson")
CONTINUOUS: tuple[str, ...] = ("zooming", "hoo")
CONTEXTUAL: tuple[str, ...] = ("linucb", "lints")


def _class(name: str) -> type[Bandit]:
    if name not in _CLASSES:
        raise ValueError(f"unknown bandit {name!r}; valid names: {', '.join(NAMES)}")
    return _CLASSES[name]


def defaults(name: str) -> dict[str, Any]:
    """The parameters ``make(name, ...)`` accepts (besides ``seed``) and their defaults."""
    signature = inspect.signature(_class(name).__init__)
    return {
        p.name: p.default
        for p in signature.parameters.values()
        if p.kind is p.KEYWORD_ONLY and p.name != "seed"
    }


def make(name: str, *, seed: int, **params: Any) -> Bandit:
    """Build the bandit ``name`` (one of ``NAMES``) with its own generator seeded by ``seed``.

    ``params`` are the algorithm's parameters (see ``defaults(name)`` and each class); an
    unknown name or parameter is a ValueError listing the valid ones.
    """
    allowed = defaults(name)
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {', '.join(unknown)} for bandit {name!r}; "
            f"valid: {', '.join(allowed)}"
        )
    return _class(name)(seed=seed, **params)


STATE_KEYS: dict[str, tuple[type, ...]] = {
    "format": (int,),
    "name": (str,),
    "seed": (int,),
    "params": (dict,),
    "t": (int,),
    "rng": (dict,),
    "pending": (int, type(None)),
    "pending_context": (list, type(None)),
    "state": (dict,),
}
"""What a ``state_dict()`` holds at its top level, and the JSON types each key takes."""


def from_state_dict(state: dict[str, Any]) -> Bandit:
    """Rebuild a bandit from ``state_dict()`` output (after a JSON round trip, too).

    ValueError naming what is missing or wrong: not a dict, a key missing or of the wrong
    type (``STATE_KEYS``), an unknown name or parameter, or an algorithm's own state that does
    not fit its parameters (missing entries, wrong shapes, values that are not numbers).
    """
    if not isinstance(state, dict):
        raise ValueError(f"not a bandit state_dict: a JSON object is needed, got {_kind(state)}")
    missing = [key for key in STATE_KEYS if key not in state]
    if missing:
        raise ValueError(f"not a bandit state_dict: it has no {', '.join(map(repr, missing))}")
    for key, types in STATE_KEYS.items():
        value = state[key]
        if isinstance(value, bool) or not isinstance(value, types):
            allowed = " or ".join("null" if t is type(None) else t.__name__ for t in types)
            raise ValueError(f"bandit state_dict's {key!r} must be {allowed}, got {_kind(value)}")
    for key in ("t", "pending"):
        if state[key] is not None and state[key] < 0:
            raise ValueError(f"bandit state_dict's {key!r} must be >= 0, got {state[key]}")
    if "seed" in state["params"]:
        raise ValueError("bandit state_dict's 'params' must not hold 'seed' (it is its own key)")
    bandit = make(state["name"], seed=state["seed"], **state["params"])
    context = state["pending_context"]
    if context is not None and (not bandit.takes_context or len(context) != bandit.context_dim):
        dim = bandit.context_dim if bandit.takes_context else None
        raise ValueError(
            f"bandit state_dict's 'pending_context' must be null or {dim} numbers for "
            f"{bandit.name!r}, got a list of {len(context)}"
        )
    _check_entries(bandit, state["state"])
    try:
        bandit.load_state_dict(state)
        context = np.zeros(bandit.context_dim) if bandit.takes_context else None
        bandit.info(context)  # reads every part of the state; draws nothing
        bandit.best_weight(context)
    except (KeyError, TypeError, IndexError, ValueError, np.linalg.LinAlgError) as error:
        raise ValueError(f"bandit state_dict of {state['name']!r} does not load: {error}") from None
    return bandit


def _kind(value: Any) -> str:
    """A JSON value's kind, for a message."""
    return {dict: "an object", list: "a list", str: "a string", type(None): "null"}.get(
        type(value), f"{type(value).__name__} {value!r}"
    )


def _check_entries(bandit: Bandit, state: dict[str, Any]) -> None:
    """ValueError unless ``state`` (a state_dict's "state") has the entries and shapes that
    ``bandit``'s own has: the same shapes where its parameters fix them, and where the
    algorithm grows (hoo's nodes, zooming's arms) one length shared by every entry."""
    fresh = bandit.state_dict()["state"]
    if set(state) != set(fresh):
        raise ValueError(
            f"bandit state_dict of {bandit.name!r}: its 'state' must hold "
            f"{', '.join(sorted(fresh))}; got {', '.join(sorted(map(str, state))) or 'nothing'}"
        )
    lengths = set()
    for key, value in state.items():
        try:
            shape = unpacked(value).shape  # nested lists, or a packed array
        except (TypeError, ValueError):
            raise ValueError(
                f"bandit state_dict of {bandit.name!r}: state {key!r} must be an array of numbers"
            ) from None
        want = unpacked(fresh[key]).shape
        grows = bandit.name in CONTINUOUS
        if len(shape) != len(want) or shape[grows:] != want[grows:]:
            raise ValueError(
                f"bandit state_dict of {bandit.name!r}: state {key!r} has shape {shape}, "
                f"its parameters give {('n', *want[1:]) if grows else want}"
            )
        lengths.add(shape[0] if shape else 0)
    if bandit.name in CONTINUOUS and len(lengths) > 1:
        raise ValueError(
            f"bandit state_dict of {bandit.name!r}: its state's entries must have one length, "
            f"got {sorted(lengths)}"
        )
