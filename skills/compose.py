"""Eq. 9: the weighted composition of entropy-regularised skills.

    Q_w(s, a) = tau * log( sum_i w_i * exp(Q_i(s, a) / tau) )

computed as a logsumexp of Q_i / tau + log w_i, so it neither overflows nor underflows for any
|Q| / tau a float holds; a skill of weight 0 drops out. Weights must be finite, >= 0, not all
zero, one per skill; they are normalised to sum 1 (Eq. 9 is stated on the simplex, and scaling
every weight by c only shifts Q_w by tau * log c, which changes no policy).
"""

from __future__ import annotations

import sys
from typing import TypeVar

import numpy as np

Array = TypeVar("Array")


def check_weights(w: object, n_skills: int) -> np.ndarray:
    """Weights validated and normalised to sum 1, as float64 [n_skills]."""
    weights = np.asarray(w, dtype=np.float64).reshape(-1) if np.ndim(w) <= 1 else None
    if weights is None or len(weights) != n_skills:
        raise ValueError(f"weights must be {n_skills} numbers, one per skill, got {w!r}")
    if not np.isfinite(weights).all() or (weights < 0).any() or not (weights > 0).any():
        raise ValueError(f"weights must be finite, >= 0 and not all 0, got {weights.tolist()}")
    return weights / weights.sum()


def compose(qs: Array, w: object, tau: float) -> Array:
    """Eq. 9 over a stack of Q-values `qs` [n_skills, ...], numpy array or torch tensor alike.

    Returns Q_w with the stack's other dimensions, of the same kind, dtype and device as `qs`.
    """
    if not (isinstance(tau, int | float | np.floating) and np.isfinite(tau) and tau > 0):
        raise ValueError(f"tau must be a finite number > 0, got {tau!r}")
    weights = check_weights(w, len(qs))
    keep = np.flatnonzero(weights > 0)
    log_w = np.log(weights[keep]).reshape(-1, *[1] * (np.ndim(qs) - 1))
    torch = sys.modules.get("torch")
    if torch is not None and isinstance(qs, torch.Tensor):
        kept = qs.index_select(0, torch.as_tensor(keep, device=qs.device))
        z = kept / tau + torch.as_tensor(log_w, dtype=qs.dtype, device=qs.device)
        return tau * torch.logsumexp(z, dim=0)
    values = np.asarray(qs)
    dtype = values.dtype if np.issubdtype(values.dtype, np.floating) else np.float64
    z = values[keep].astype(dtype, copy=False) / tau + log_w.astype(dtype)
    top = z.max(axis=0)
    return tau * (top + np.log(np.exp(z - top).sum(axis=0)))
