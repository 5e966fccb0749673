"""The user's preferences: what the bandit's reward, an episode's return, is measured in.

A preference gives each object kind a value v(o) and every step a cost c, scored like the base
tasks: every step gives -c, except the pickup of o, which gives v(o) instead; an episode that
times out scores its step costs only.

A preference is named by one string, its preset, `NAME` or `NAME:key=value,...`, which
identifies it fully (with the run's seed, for the hidden function of a contextual one) and
travels as `RunSpec.preset` through run names, recordings' /config, results and reports.
`Preference(text, seed)` reads it; `Preference.text` is its canonical form (parameters in a
fixed order, defaults left out, numbers in their shortest exact form), which reads back to the
same preference. Presets (docs/presets.md has each one's exact mu(w) and best weight w*):

- `paper`: the purple circle and the beige square worth +1, the other objects -1, c = 0.1 (the
  paper's). Under the oracle's skills mu(w) is flat: every w in [0.07, 0.93] is within 0.001 of
  the best, so it asks whether to compose, not which weight is best.
- `paper-contextual[:d=D]` (d = 100 unless given, 1 <= d <= 10000): each iteration draws a
  context x in [0, 5]^d; a hidden function of x, drawn from the run's seed and never shown to
  the bandit, sets the two objects' values: s(x) = sigmoid(2 u.(x - 2.5) / sd) with u a random
  unit vector and sd = 5 / sqrt(12) the standard deviation of u.x, and v(purple circle) =
  2 s - 1, v(beige square) = 1 - 2 s; the other objects stay at -1, c = 0.1. The values sum to
  0, so one goal is nearly always unwanted and w*(x) is 0 or 1 in 83% of contexts (the paper's
  design; d = 100 is the paper's, and draws exactly what this preset always drew).
- `unequal:dv=DV` (0 <= DV <= 2): v(purple circle) = 1, v(beige square) = 1 - dv, the other
  objects -1, c = 0.1: a context-free preset whose best weight moves with dv, from the paper's
  plateau (dv = 0) to w* of about 0.76 to 0.97 (0 < dv <= 0.1), 0.98 to 0.99 (0.1 < dv < 0.42)
  and 1 (one skill alone) beyond.
- `contextual-positive[:d=D]`: contexts as paper-contextual's, with the same hidden direction
  u, but both goals stay wanted: s(x) = sigmoid(0.03 u.(x - 2.5) / sd), v(purple circle) = 2 s,
  v(beige square) = 2 (1 - s) (both near 1, their ratio s / (1 - s) set by x), the others -1,
  c = 0.1. The slope 0.03 is tuned so that w*(x) lies in [0.2, 0.8] in most contexts (65% of
  them at d = 100 on the truth's first 2,000 layouts, 77% on 15,000). It cannot do more than
  that: with the skills' tau = 0.05 a weight in [0.2, 0.8] only decides the layouts where both
  goals are equally far, so mu is nearly flat there (in every context some weight outside
  [0.2, 0.8] is within 0.001 of the best) and an interior w*(x) is the top of a plateau;
  docs/presets.md has the numbers.
- `custom:OBJECT=V,...[,step_cost=C]`: any finite values for any of the six objects (an object
  not named is worth -1, as a base task's non-goal objects are) and any finite step cost
  C >= 0 (0.1 unless given). `custom` alone has every object at -1. `custom_preset` builds this
  text from the command line's `--values` and `--step-cost`, `values_preset` from six numbers.

Bad input (an unknown preset or object, a parameter a preset does not take, a number that is
not finite, dv or d out of range, a negative step cost) is one ValueError naming the value and
what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from numbers import Integral
from types import MappingProxyType

import numpy as np

import bandits
from lab.env.game import OBJECTS, OTHER_REWARD, STEP_REWARD

PRESETS = ("paper", "paper-contextual", "unequal", "contextual-positive", "custom")
"""The presets' names; a preset's text is NAME or NAME:key=value,... (see the module doc)."""
EXAMPLES = (
    "paper",
    "paper-contextual",
    "paper-contextual:d=5",
    "unequal:dv=0.05",
    "contextual-positive",
    "contextual-positive:d=5",
    "custom:purple_circle=1,beige_square=0.5",
)
"""A valid text of each preset, for menus and help."""
SYNTAX = (
    "paper, paper-contextual[:d=D], unequal:dv=DV, contextual-positive[:d=D], "
    "custom:OBJECT=V,...[,step_cost=C]"
)
"""How the presets are written, for error messages and help."""
CONTEXTUAL_PRESETS = ("paper-contextual", "contextual-positive")
CONTEXT_DIM = 100
"""The default context dimension d of a contextual preset (the paper's)."""
CONTEXT_DIM_RANGE = (1, 10_000)
CONTEXT_HIGH = 5.0
"""Contexts are drawn uniformly from [0, CONTEXT_HIGH]^d."""
DV_RANGE = (0.0, 2.0)
"""The range of `unequal`'s dv: from equal values to the beige square worth -1 like the rest."""
DEFAULT_STEP_COST = -STEP_REWARD
OTHER_VALUE = OTHER_REWARD
"""The value of an object a preset does not name: -1, as a base task's non-goal objects."""
SHARPNESS = {"paper-contextual": 2.0, "contextual-positive": 0.03}
"""The slope k of s(x) = sigmoid(k u.(x - 2.5) / sd) in each contextual preset."""
PURPLE, BEIGE = OBJECTS.index("purple_circle"), OBJECTS.index("beige_square")


def preset_for(bandit: str) -> str:
    """The paper's preset of a bandit: paper-contextual for a contextual one, else paper."""
    return "paper-contextual" if bandit in bandits.CONTEXTUAL else "paper"


def number_text(x: float) -> str:
    """A number as preset texts write it: its shortest exact form, without a trailing `.0`."""
    text = repr(float(x) + 0.0)  # + 0.0: -0.0 is written 0
    return text[:-2] if text.endswith(".0") else text


def _number(key: str, value: str, text: str) -> float:
    try:
        x = float(value)
    except ValueError:
        x = math.nan
    if not math.isfinite(x):
        raise ValueError(f"{key} must be a finite number, got {value!r} in preset {text!r}")
    return x


def _step_cost(value: float | str, text: str) -> float:
    try:
        cost = float(value)
    except ValueError:
        cost = math.nan
    if not (math.isfinite(cost) and cost >= 0):
        raise ValueError(f"step_cost must be a finite number >= 0, got {value!r} in {text!r}")
    return cost + 0.0


def _items(name: str, rest: str, text: str) -> dict[str, str]:
    """The `key=value` items after a preset's colon, checked for form and repeats."""
    items: dict[str, str] = {}
    for item in rest.split(","):
        key, equals, value = (part.strip() for part in item.partition("="))
        if not equals or not key or not value:
            raise ValueError(
                f"a preset's parameters are written {name}:KEY=VALUE,...; got {item.strip()!r} "
                f"in {text!r}"
            )
        if key in items:
            raise ValueError(f"{key} is given twice in preset {text!r}")
        items[key] = value
    return items


def _takes_only(name: str, items: dict[str, str], allowed: tuple[str, ...], text: str) -> None:
    for key in items:
        if key not in allowed:
            takes = f"it takes {', '.join(allowed)}" if allowed else "it takes no parameters"
            raise ValueError(f"preset {name} takes no parameter {key!r} ({text!r}); {takes}")


def _dimension(value: str, text: str) -> int:
    low, high = CONTEXT_DIM_RANGE
    try:
        d = int(value)
    except ValueError:
        d = None
    if d is None or not low <= d <= high:
        raise ValueError(
            f"d (the context dimension) must be a whole number in [{low}, {high}], "
            f"got {value!r} in preset {text!r}"
        )
    return d


def _parse(text: str) -> tuple[str, dict[str, float | int]]:
    """The preset's name and its parameters (all of them, defaults filled in), checked."""
    if not isinstance(text, str):
        raise ValueError(f"a preset is a string ({SYNTAX}), got {text!r}")
    name, colon, rest = (part.strip() for part in text.partition(":"))
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r} in {text!r}; presets: {SYNTAX}")
    items = _items(name, rest, text) if colon else {}
    if name == "paper":
        _takes_only(name, items, (), text)
        return name, {}
    if name in CONTEXTUAL_PRESETS:
        _takes_only(name, items, ("d",), text)
        return name, {"d": _dimension(items["d"], text) if "d" in items else CONTEXT_DIM}
    if name == "unequal":
        _takes_only(name, items, ("dv",), text)
        low, high = DV_RANGE
        if "dv" not in items:
            raise ValueError(
                f"preset unequal needs dv: unequal:dv=DV with {low:g} <= DV <= {high:g}"
            )
        dv = _number("dv", items["dv"], text) + 0.0
        if not low <= dv <= high:
            raise ValueError(f"dv must be in [{low:g}, {high:g}], got {items['dv']!r} in {text!r}")
        return name, {"dv": dv}
    params: dict[str, float | int] = {o: OTHER_VALUE for o in OBJECTS}
    for key, value in items.items():
        if key == "step_cost":
            continue
        if key not in OBJECTS:
            raise ValueError(
                f"preset custom takes no parameter {key!r} ({text!r}); it takes an object's "
                f"value OBJECT=V, OBJECT one of {', '.join(OBJECTS)}, and step_cost=C"
            )
        params[key] = _number(key, value, text) + 0.0
    params["step_cost"] = _step_cost(items.get("step_cost", DEFAULT_STEP_COST), text)
    return name, params


def _canonical(name: str, params: dict[str, float | int]) -> str:
    """The preset's text: its parameters in a fixed order, those at their defaults left out."""
    if name in CONTEXTUAL_PRESETS:
        items = [f"d={params['d']}"] if params["d"] != CONTEXT_DIM else []
    elif name == "unequal":
        items = [f"dv={number_text(params['dv'])}"]
    elif name == "custom":
        items = [f"{o}={number_text(params[o])}" for o in OBJECTS if params[o] != OTHER_VALUE]
        if params["step_cost"] != DEFAULT_STEP_COST:
            items.append(f"step_cost={number_text(params['step_cost'])}")
    else:
        items = []
    return f"{name}:{','.join(items)}" if items else name


def preset_text(text: str) -> str:
    """The canonical text of a preset (ValueError, naming what is wrong, if it is not one)."""
    return _canonical(*_parse(text))


def custom_preset(values_text: str, step_cost: float | str | None = None) -> str:
    """The `custom` preset of the command line's `--values OBJECT=V,...` (objects not named
    are worth -1) and `--step-cost C` (None: 0.1), in canonical form."""
    items = values_text.strip()
    if step_cost is not None:
        cost = number_text(step_cost) if not isinstance(step_cost, str) else step_cost.strip()
        items = f"{items},step_cost={cost}" if items else f"step_cost={cost}"
    return preset_text(f"custom:{items}" if items else "custom")


def values_preset(values: Sequence[float], step_cost: float) -> str:
    """The `custom` preset of six object values (in the order of `lab.env.game.OBJECTS`) and a
    step cost, in canonical form: what a person's hand-set values are called."""
    values = np.asarray(values, dtype=np.float64)
    if values.shape != (len(OBJECTS),):
        raise ValueError(f"values are one per object ({', '.join(OBJECTS)}), got {values!r}")
    items = [f"{o}={number_text(v)}" for o, v in zip(OBJECTS, values, strict=True)]
    cost = number_text(step_cost) if math.isfinite(float(step_cost)) else str(step_cost)
    return custom_preset(",".join(items), cost)


@dataclass(frozen=True)
class Preference:
    """Object values (maybe depending on a context) and a step cost; see the module docstring.

    `Preference(text, seed)`: `text` any preset text (`paper`, `unequal:dv=0.05`, ...), kept in
    canonical form as `preset` (also `text`); `seed` draws a contextual preset's hidden
    direction. Two preferences are equal when their canonical texts and seeds are.
    """

    preset: str
    seed: int
    name: str = field(init=False, compare=False)
    """the preset's name, one of `PRESETS`"""
    params: Mapping[str, float | int] = field(init=False, compare=False, repr=False)
    """the preset's parameters, defaults filled in"""
    step_cost: float = field(init=False, compare=False)
    context_dim: int | None = field(init=False, compare=False)
    """d, the length of a context (None for a context-free preset)"""
    _values: np.ndarray = field(init=False, compare=False, repr=False)
    _u: np.ndarray | None = field(init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        name, params = _parse(self.preset)
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, Integral) or seed < 0:
            raise ValueError(f"a preference's seed must be a whole number >= 0, got {seed!r}")
        put = object.__setattr__
        put(self, "preset", _canonical(name, params))
        put(self, "seed", int(seed))
        put(self, "name", name)
        put(self, "params", MappingProxyType(params))
        values = np.full(len(OBJECTS), OTHER_VALUE)
        step_cost, d, direction = DEFAULT_STEP_COST, None, None
        if name == "paper":
            values[[PURPLE, BEIGE]] = 1.0
        elif name == "unequal":
            values[PURPLE], values[BEIGE] = 1.0, 1.0 - params["dv"]
        elif name == "custom":
            values[:] = [params[o] for o in OBJECTS]
            step_cost = params["step_cost"]
        else:
            d = int(params["d"])
            u = np.random.default_rng([self.seed, 7]).normal(size=d)
            direction = u / np.linalg.norm(u)
            direction.setflags(write=False)
        values.setflags(write=False)
        put(self, "step_cost", float(step_cost))
        put(self, "context_dim", d)
        put(self, "_values", values)
        put(self, "_u", direction)

    @property
    def text(self) -> str:
        """The canonical text: `Preference(p.text, p.seed) == p`."""
        return self.preset

    @property
    def contextual(self) -> bool:
        return self.context_dim is not None

    def context(self, rng: np.random.Generator) -> np.ndarray | None:
        """A fresh context x_t, uniform in [0, 5]^d (None for a context-free preset)."""
        return rng.uniform(0.0, CONTEXT_HIGH, self.context_dim) if self.contextual else None

    def _direction(self) -> np.ndarray:
        """The hidden unit vector u of s(x), drawn from the seed (as the preset always drew it;
        a context-free preset's is the one its contextual twin of d = 100 would draw)."""
        if self._u is not None:
            return self._u
        u = np.random.default_rng([self.seed, 7]).normal(size=CONTEXT_DIM)
        return u / np.linalg.norm(u)

    def hidden(self, context: np.ndarray) -> float:
        """s(x) of a contextual preset, in (0, 1): it sets the two goals' values (see the
        module docstring); ValueError unless the context is d finite numbers."""
        if self._u is None:
            raise ValueError(f"preset {self.preset} is context-free: it has no s(x)")
        x = np.asarray(context, dtype=np.float64)
        if x.shape != (self.context_dim,) or not np.isfinite(x).all():
            raise ValueError(
                f"preset {self.preset} needs a context of {self.context_dim} finite numbers, "
                f"got shape {x.shape}"
            )
        spread = CONTEXT_HIGH / np.sqrt(12.0)
        k = SHARPNESS[self.name]
        return 1.0 / (1.0 + np.exp(-k * self._u @ (x - CONTEXT_HIGH / 2) / spread))

    def values(self, context: np.ndarray | None = None) -> np.ndarray:
        """v(o) for the six objects, in the order of `lab.env.game.OBJECTS` (a new array). A
        contextual preset needs the context; a context-free one ignores it."""
        values = self._values.copy()
        if not self.contextual:
            return values
        if context is None:
            raise ValueError(f"preset {self.preset} needs a context of {self.context_dim} numbers")
        s = self.hidden(context)
        if self.name == "paper-contextual":
            values[PURPLE], values[BEIGE] = 2 * s - 1, 1 - 2 * s
        else:
            values[PURPLE], values[BEIGE] = 2 * s, 2 * (1 - s)
        return values
