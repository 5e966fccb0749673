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
"""

from __future__ import annotations

import inspect
from typing import Any

from bandits._core import TIE_RULES, TIE_TOL, Bandit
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
    "TIE_RULES",
    "TIE_TOL",
    "UCB",
    "Bandit",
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


def from_state_dict(state: dict[str, Any]) -> Bandit:
    """Rebuild a bandit from ``state_dict()`` output (after a JSON round trip, too)."""
    if not isinstance(state, dict) or "name" not in state:
        raise ValueError("not a bandit state_dict: it has no 'name'")
    bandit = make(state["name"], seed=state["seed"], **state["params"])
    bandit.load_state_dict(state)
    return bandit
