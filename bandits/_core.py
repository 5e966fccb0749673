"""The interface every bandit shares, and the helpers the algorithms share.

Protocol (Algorithm 1 of the paper): ``w = b.select(context)`` then ``b.update(w, reward,
context)``, strictly alternating. The base class owns everything that is not the algorithm
itself: the seeded ``numpy.random.Generator``, the pending selection, the validation of
parameters, contexts, weights and rewards, and the JSON-serialisable ``state_dict``.

Ties (``argmax_tied``): values within ``TIE_TOL`` of the maximum, relative to ``max(1, |max|)``,
are tied; ``+inf`` (an untried arm, an unvisited node) ties only with ``+inf``, so untried arms
always come first. A tie is then broken by the ``ties`` rule: ``"random"`` (default, a seeded
uniform pick among the tied), ``"first"`` (lowest index, as MABWiser's ``np.argmax``) or
``"last"`` (highest index, as PyXAB's ``>=`` scan).

Horizon (``effective_horizon``): algorithms whose confidence terms use ``ln T`` (HOO, Zooming)
take ``horizon=None`` (anytime) or a planned number of rounds ``T``. After ``n`` rewards they
use ``H(n)``: the given horizon while ``n <= T``, else (always, when ``T`` is None) the next
power of two ``2**ceil(log2 n)``, so ``H`` changes only O(log n) times.
"""

from __future__ import annotations

import abc
import base64
import copy
import math
import numbers
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

TIE_TOL = 1e-12
"""Relative tolerance within which two scores count as tied (see the module docstring)."""

TIE_RULES = ("random", "first", "last")
LARGEST = float(np.finfo(float).max)
STATE_FORMAT = 1


# ----------------------------------------------------------------------------- validation


def check_real(
    name: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return ``value`` as a float, or raise ValueError naming it and the allowed range."""
    allowed = "a finite number"
    if low is not None:
        allowed += f" {'>' if low_open else '>='} {low:g}"
    if high is not None:
        allowed += f"{' and' if low is not None else ''} {'<' if high_open else '<='} {high:g}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be {allowed}; got {value!r}")
    v = float(value)
    bad = not math.isfinite(v)
    if low is not None:
        bad = bad or (v <= low if low_open else v < low)
    if high is not None:
        bad = bad or (v >= high if high_open else v > high)
    if bad:
        raise ValueError(f"{name} must be {allowed}; got {value!r}")
    return v


def check_int(name: str, value: Any, *, low: int) -> int:
    """Return ``value`` as an int >= ``low``, or raise ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}; got {value!r}")
    return int(value)


def check_choice(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``allowed``, else raise ValueError listing them."""
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}; got {value!r}")
    return value


def check_reward(reward: Any) -> float:
    """A reward must be a finite real number (NaN and infinities are rejected)."""
    if isinstance(reward, bool) or not isinstance(reward, numbers.Real):
        raise ValueError(f"reward must be a finite real number; got {reward!r}")
    r = float(reward)
    if not math.isfinite(r):
        raise ValueError(f"reward must be a finite real number; got {reward!r}")
    return r


# ----------------------------------------------------------------------------- shared helpers


def break_tie(n_tied: int, rng: np.random.Generator, ties: str) -> int:
    """Position (0 .. n_tied - 1) of the winner among ``n_tied`` tied candidates, in order."""
    if n_tied == 1 or ties == "first":
        return 0
    if ties == "last":
        return n_tied - 1
    return int(rng.integers(n_tied))


def tie_thresholds(best: np.ndarray) -> np.ndarray:
    """Per entry of ``best`` (a maximum of scores): scores ``>=`` this value tie with it,
    ``best - TIE_TOL * max(1, |best|)``, and ``+inf`` for ``+inf`` (the scale is capped at the
    largest float, so that ``inf - TIE_TOL * inf`` never arises)."""
    scale = np.minimum(np.maximum(np.abs(best), 1.0), LARGEST)
    return best - TIE_TOL * scale


def argmax_rows(
    values: np.ndarray, rngs: Sequence[np.random.Generator], ties: Sequence[str]
) -> np.ndarray:
    """Per row of ``values`` (runs x candidates): the index of the row's maximum, ties (see
    ``TIE_TOL``) broken by that row's ``ties`` rule with that row's generator (drawn only for
    the rows with a random tie, as ``argmax_tied`` draws)."""
    tied = values >= tie_thresholds(values.max(axis=1))[:, None]
    n_tied = tied.sum(axis=1)
    choices = tied.argmax(axis=1)
    for row in np.flatnonzero(n_tied > 1):
        if ties[row] != "first":
            position = break_tie(int(n_tied[row]), rngs[row], ties[row])
            choices[row] = np.flatnonzero(tied[row])[position]
    return choices


def argmax_tied(values: np.ndarray, rng: np.random.Generator, ties: str) -> int:
    """Index of the maximum of ``values``, ties (see ``TIE_TOL``) broken by the ``ties`` rule."""
    return int(argmax_rows(values[None], (rng,), (ties,))[0])


def draw_rows(p: np.ndarray, rngs: Sequence[np.random.Generator]) -> np.ndarray:
    """Per row of probabilities ``p`` (runs x arms): an index drawn with those probabilities,
    exactly as ``rng.choice(n_arms, p=row)`` draws it (one uniform from the row's generator,
    then the first index whose cumulative probability exceeds it)."""
    cdf = np.cumsum(p, axis=1)
    cdf /= cdf[:, -1:]
    uniform = np.array([rng.random() for rng in rngs])
    return (cdf <= uniform[:, None]).sum(axis=1)


def means_of(sums: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Per-arm mean ``sums / counts`` over real pulls only; NaN where ``counts == 0``."""
    return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def most_pulled(counts: np.ndarray, means: np.ndarray) -> int:
    """Index of the most-pulled arm; ties: higher mean (NaN lowest), then lower index.

    Deterministic: introspection never consumes the bandit's randomness.
    """
    keys = (-np.arange(counts.size), np.nan_to_num(means, nan=-np.inf), counts)
    return int(np.lexsort(keys)[-1])


def effective_horizon(n: int, horizon: int | None) -> int:
    """``H(n)`` after ``n >= 1`` rewards: ``horizon`` while ``n <= horizon``, else (and always
    when ``horizon`` is None) ``2**ceil(log2 n)``, the next power of two."""
    if horizon is not None and n <= horizon:
        return horizon
    return 1 << max(n - 1, 0).bit_length()


def stick_breaking(u: Any) -> np.ndarray:
    """Map points of the unit box [0, 1]^(n-1) (the last axis of ``u``) onto the simplex of n
    weights.

    ``w_1 = u_1``, ``w_k = u_k * prod_{j<k} (1 - u_j)``, ``w_n = prod_j (1 - u_j)``; for two
    skills this is ``(u, 1 - u)``.
    """
    u = np.asarray(u, dtype=float)
    w = np.empty((*u.shape[:-1], u.shape[-1] + 1))
    rest = np.ones(u.shape[:-1])
    for k in range(u.shape[-1]):
        w[..., k] = u[..., k] * rest
        rest = rest * (1.0 - u[..., k])
    w[..., -1] = rest
    return w


def packed(array: np.ndarray) -> dict[str, Any]:
    """A float array as JSON, exactly: its shape and its float64 bytes (little-endian) in
    base64. (As lists a LinUCB state's 112,000 floats are 2.5 MB of JSON text, 57 ms to write;
    packed, 1.2 MB and 3 ms.)"""
    a = np.ascontiguousarray(array, dtype="<f8")
    return {"shape": list(a.shape), "float64": base64.b64encode(a.tobytes()).decode("ascii")}


def unpacked(value: Any) -> np.ndarray:
    """The float array of `packed` (or of nested lists, as states of format 1 before packing
    hold them); ValueError if it is neither."""
    if not isinstance(value, dict):
        return np.array(value, dtype=float)
    try:
        data = base64.b64decode(value["float64"], validate=True)
        return np.frombuffer(data, dtype="<f8").reshape(value["shape"]).astype(float)
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"not a packed float array ({error})") from None


# ----------------------------------------------------------------------------- the interface


class Bandit(abc.ABC):
    """One bandit algorithm: ``select``/``update`` alternate; state round-trips through JSON.

    Subclasses implement ``_choose`` (pick an arm/node index for a validated context),
    ``_weight_of`` (its weight vector), ``_learn`` (the algorithm's update), ``_state`` /
    ``_load`` (their own arrays as JSON-able lists), ``info`` and ``best_weight``.

    Public attributes: ``name``, ``takes_context``, ``n_skills``, ``seed``, ``params`` (the
    resolved constructor parameters, JSON-able, enough to rebuild the bandit with ``make``) and
    ``t`` (the number of rewards received).
    """

    name: ClassVar[str]
    takes_context: ClassVar[bool] = False

    def __init__(self, *, seed: int, n_skills: int, ties: str = "random") -> None:
        self.seed = check_int("seed", seed, low=0)
        self.n_skills = check_int("n_skills", n_skills, low=2)
        self.ties = check_choice("ties", ties, TIE_RULES)
        self.context_dim = 0
        self.params: dict[str, Any] = {}
        self.t = 0
        self._rng = np.random.default_rng(self.seed)
        self._pending: int | None = None
        self._pending_w = np.zeros(0)
        self._pending_context: np.ndarray | None = None

    # -- the protocol --------------------------------------------------------------------

    def select(self, context: Any = None) -> np.ndarray:
        """Choose the next weight vector: shape ``(n_skills,)``, ``w >= 0``, ``sum(w) == 1``."""
        x = self._check_context(context)
        self._check_select()
        choice = self._choose(x)
        self._pending = choice
        self._pending_context = x
        self._pending_w = self._weight_of(choice).copy()
        return self._pending_w.copy()

    def update(self, w: Any, reward: Any, context: Any = None) -> None:
        """Learn from ``reward`` for the pending selection ``w`` (made with ``context``)."""
        x = self._check_context(context)
        r = self._check_update(w, reward, x)
        self._learn(self._pending, r, x)
        self.t += 1
        self._pending = None
        self._pending_context = None

    def _check_select(self) -> None:
        """ValueError unless a selection may be made now (none is pending)."""
        if self._pending is not None:
            raise ValueError(
                f"select() called again before update(); the pending selection is "
                f"w={self._pending_w.tolist()}: select and update must alternate"
            )

    def _check_update(self, w: Any, reward: Any, x: np.ndarray | None) -> float:
        """The reward as a float, or ValueError unless ``w`` and the validated context ``x``
        are the pending selection's and ``reward`` is a finite number."""
        if self._pending is None:
            raise ValueError("update() called without a pending selection; call select() first")
        expected = self._pending_w
        try:
            given = np.asarray(w, dtype=float)
        except (TypeError, ValueError):
            given = None
        if (
            given is None
            or given.shape != expected.shape
            or not float(np.max(np.abs(given - expected))) <= TIE_TOL
        ):
            raise ValueError(
                f"update() got w={w!r}, which is not the pending selection "
                f"w={expected.tolist()}; select and update must alternate"
            )
        if x is not None and not np.array_equal(x, self._pending_context):
            raise ValueError(
                "update() got a context different from the one given to select(); "
                "pass the same context to both"
            )
        return check_reward(reward)

    def _check_context(self, context: Any) -> np.ndarray | None:
        if not self.takes_context:
            if context is not None:
                raise ValueError(f"{self.name} takes no context; got context={context!r}")
            return None
        if context is None:
            raise ValueError(
                f"{self.name} needs a context of shape ({self.context_dim},); got None"
            )
        try:
            x = np.array(context, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(
                f"context must be {self.context_dim} finite numbers; got {context!r}"
            ) from None
        if x.shape != (self.context_dim,):
            raise ValueError(
                f"context must have shape ({self.context_dim},) (context_dim); got shape {x.shape}"
            )
        if not np.all(np.isfinite(x)):
            bad = np.flatnonzero(~np.isfinite(x))
            raise ValueError(
                f"context must be finite; got {x[bad[0]]} at index {int(bad[0])} "
                f"({bad.size} non-finite entries)"
            )
        return x

    # -- persistence ---------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to resume exactly, as plain JSON types (``json.dumps`` works,
        also with ``allow_nan=False``); a copy, which later rounds do not change."""
        return {
            "format": STATE_FORMAT,
            "name": self.name,
            "seed": self.seed,
            "params": copy.deepcopy(self.params),
            "t": self.t,
            "rng": self._rng.bit_generator.state,
            "pending": self._pending,
            "pending_context": (
                None if self._pending_context is None else self._pending_context.tolist()
            ),
            "state": self._state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Resume from ``state_dict()`` output: further choices equal the uninterrupted run's.

        The state must come from a bandit of the same name and parameters (ValueError if not).
        """
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            raise ValueError(f"not a bandit state_dict of format {STATE_FORMAT}")
        if state.get("name") != self.name:
            raise ValueError(f"state is for bandit {state.get('name')!r}, not {self.name!r}")
        if state.get("params") != self.params:
            raise ValueError(
                f"state was saved with params {state.get('params')!r}, "
                f"this bandit has {self.params!r}"
            )
        self.seed = state["seed"]
        self.t = state["t"]
        self._rng.bit_generator.state = state["rng"]
        self._pending = state["pending"]
        ctx = state["pending_context"]
        self._pending_context = None if ctx is None else np.array(ctx, dtype=float)
        self._load(state["state"])
        self.__dict__.pop("_alone", None)  # views of arrays `_load` may have replaced since
        pending = self._pending
        self._pending_w = np.zeros(0) if pending is None else self._weight_of(pending).copy()

    # -- many bandits of one class together (``bandits.batch``) -----------------------------

    batch_arrays: ClassVar[tuple[str, ...]] = ()
    """The attributes (numpy arrays) a batch stacks, one row per bandit; the classes that name
    none are advanced one bandit at a time by the defaults below."""

    batch_grows: ClassVar[bool] = False
    """Whether the batch arrays grow along their first axis (one entry per tree node)."""
    batch_fill: ClassVar[dict[str, float]] = {}
    """What the spare room of growing arrays holds, per array (0 where none is named)."""

    def _row_params(self) -> dict[str, float]:
        """The numbers the rows' algorithm reads per bandit (its parameters)."""
        return {}

    @classmethod
    def _choose_rows(cls, rows: Any, x: np.ndarray | None) -> np.ndarray:
        """Each row's choice for its context ``x[i]``: by default each bandit's ``_choose``."""
        members = rows.members
        return np.array([b._choose(None if x is None else x[i]) for i, b in enumerate(members)])

    @classmethod
    def _weights_rows(cls, rows: Any, choices: np.ndarray) -> np.ndarray:
        """Each row's weight vector for its choice (``_weight_of``), [rows, n_skills]."""
        return np.array([b._weight_of(c) for b, c in zip(rows.members, choices, strict=True)])

    @classmethod
    def _check_rows(cls, rows: Any, rewards: np.ndarray) -> None:
        """ValueError before any row learns if a reward does not suit a row's algorithm (by
        default every finite reward does)."""
        return None

    @classmethod
    def _learn_rows(
        cls, rows: Any, choices: np.ndarray, rewards: np.ndarray, x: np.ndarray | None
    ) -> None:
        """Each row learns its reward: by default each bandit's ``_learn``."""
        for i, b in enumerate(rows.members):
            b._learn(int(choices[i]), float(rewards[i]), None if x is None else x[i])

    # -- what each algorithm provides --------------------------------------------------------

    @abc.abstractmethod
    def _choose(self, x: np.ndarray | None) -> int: ...

    @abc.abstractmethod
    def _weight_of(self, choice: int) -> np.ndarray: ...

    @abc.abstractmethod
    def _learn(self, choice: int, reward: float, x: np.ndarray | None) -> None: ...

    @abc.abstractmethod
    def _state(self) -> dict[str, Any]: ...

    @abc.abstractmethod
    def _load(self, state: dict[str, Any]) -> None: ...

    @abc.abstractmethod
    def info(self, context: Any = None) -> dict[str, np.ndarray]:
        """Plain arrays for recording; the keys are documented per algorithm."""

    @abc.abstractmethod
    def best_weight(self, context: Any = None) -> np.ndarray:
        """The current best-weight estimate (the rule is documented per algorithm)."""
