"""Eq. 9: the weighted composition of entropy-regularised skills.

    Q_w(s, a) = tau * log( sum_i w_i * exp(Q_i(s, a) / tau) )

computed as a logsumexp of Q_i / tau + log w_i, so it neither overflows nor underflows for any
|Q| / tau a float holds; a skill of weight 0 drops out. Weights must be finite, >= 0, not all
zero, one per skill; they are normalised to sum 1 (Eq. 9 is stated on the simplex, and scaling
every weight by c only shifts Q_w by tau * log c, which changes no policy). Weights may also
differ per sample: [n_skills, *batch], one weight vector per leading index of the Q-values.

`max_weighted` is the rule the paper's original code used instead, max_i w_i Q_i, kept to show
what it does (`RULES`, `composition(rule)`): it is not Eq. 9 and not exact.
"""

from __future__ import annotations

import math
import numbers
import sys
from collections.abc import Callable
from typing import TypeVar

import numpy as np

Array = TypeVar("Array")


def check_weights(w: object, n_skills: int) -> np.ndarray:
    """Weights validated and normalised to sum 1 over skills: float64 [n_skills, *batch].

    Each weight vector is divided by its largest weight before its sum, so that weights as
    large as a float holds (1e308 each) do not overflow the sum.
    """
    try:
        weights = np.asarray(w, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"weights must be numbers, one per skill, got {w!r}") from None
    if weights.ndim == 0 or len(weights) != n_skills:
        raise ValueError(f"weights must be {n_skills} numbers, one per skill, got {w!r}")
    if not np.isfinite(weights).all() or (weights < 0).any() or not (weights > 0).any(axis=0).all():
        shown = weights.tolist() if weights.ndim == 1 else "a batch with such a vector"
        raise ValueError(f"weights must be finite, >= 0 and not all 0, got {shown}")
    scaled = weights / weights.max(axis=0)
    return scaled / scaled.sum(axis=0)


def check_tau(tau: object) -> float:
    """`tau` as a float, if it is a finite number > 0 (ValueError naming it if not)."""
    try:
        value = float(tau) if isinstance(tau, numbers.Real) and not isinstance(tau, bool) else 0.0
    except OverflowError:  # an int beyond any float
        value = math.inf
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"tau must be a finite number > 0, got {tau!r}")
    return value


def fitted_weights(w: object, qs: Array) -> np.ndarray:
    """`check_weights` of `w`, shaped to broadcast against `qs` [n_skills, ...]."""
    weights = check_weights(w, len(qs))
    if weights.shape[1:] != tuple(np.shape(qs)[1 : weights.ndim]):
        raise ValueError(
            f"weights of shape {list(weights.shape)} do not fit Q-values of shape "
            f"{list(np.shape(qs))}: per-sample weights are [n_skills, *leading shape]"
        )
    return weights.reshape(weights.shape + (1,) * (np.ndim(qs) - weights.ndim))


def compose(qs: Array, w: object, tau: float) -> Array:
    """Eq. 9 over a stack of Q-values `qs` [n_skills, ...], numpy array or torch tensor alike.

    `w` is one weight per skill [n_skills], or one vector per sample [n_skills, *batch] where
    `batch` is the leading shape of `qs[0]`. Returns Q_w with the shape of `qs[0]`, of the same
    kind, dtype and device as `qs`.
    """
    check_tau(tau)
    weights = fitted_weights(w, qs)
    with np.errstate(divide="ignore"):
        log_w = np.log(weights)
    torch = sys.modules.get("torch")
    if torch is not None and isinstance(qs, torch.Tensor):
        log_w = torch.as_tensor(log_w, dtype=qs.dtype, device=qs.device)
        z = torch.where(log_w > -torch.inf, qs / tau + log_w, -torch.inf)
        return tau * torch.logsumexp(z, dim=0)
    values = np.asarray(qs)
    dtype = values.dtype if np.issubdtype(values.dtype, np.floating) else np.float64
    with np.errstate(invalid="ignore"):
        z = np.where(log_w > -np.inf, values.astype(dtype, copy=False) / tau + log_w, -np.inf)
    z = z.astype(dtype, copy=False)
    top = z.max(axis=0)
    return tau * (top + np.log(np.exp(z - top).sum(axis=0)))


def max_weighted(qs: Array, w: object, tau: float | None = None) -> Array:
    """The original code's rule, max_i w_i Q_i, NOT the paper's Eq. 9: a skill of weight 0
    counts as Q = 0 (not as absent), and the weights scale values rather than shift them. Same
    arguments and result as `compose` (`tau`, which it does not use, only for the same call)."""
    weights = fitted_weights(w, qs)
    torch = sys.modules.get("torch")
    if torch is not None and isinstance(qs, torch.Tensor):
        return (torch.as_tensor(weights, dtype=qs.dtype, device=qs.device) * qs).amax(dim=0)
    values = np.asarray(qs)
    dtype = values.dtype if np.issubdtype(values.dtype, np.floating) else np.float64
    return (weights * values.astype(dtype, copy=False)).max(axis=0).astype(dtype, copy=False)


RULES = {"eq9": compose, "max-weighted": max_weighted}
"""The composition rules by name: the paper's Eq. 9, and the original code's max_i w_i Q_i."""
RULE_NAMES = {
    "eq9": "Eq. 9 (the paper's)",
    "max-weighted": "max_i w_i Q_i (the original code's rule, NOT Eq. 9)",
}
"""How each rule is named to a user, wherever a run's rule is shown."""


def composition(rule: str) -> Callable[[Array, object, float], Array]:
    """The rule named `rule` (one of `RULES`)."""
    if rule not in RULES:
        raise ValueError(f"unknown composition rule {rule!r}; rules: {', '.join(RULES)}")
    return RULES[rule]
