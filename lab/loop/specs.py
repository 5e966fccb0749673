"""What one run of Algorithm 1 is: a bandit with its parameters, a seed, a preset (`RunSpec`).

A bandit's parameters are those its class declares (`bandits.defaults(name)`); the lab keeps no
list of them. `parse_params` reads them as people write them, `NAME=VALUE, ...`, on the command
line (`--param`) and in the GUI; `tunable` names those a person tunes (real-valued defaults).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from typing import Any

import bandits

DERIVED = ("n_skills",)
"""Parameters a run sets itself: the number of skills follows the skills composed."""


@dataclass(frozen=True)
class RunSpec:
    """One run of Algorithm 1: a bandit, its parameters, a seed, a preset."""

    bandit: str
    params: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    preset: str = "paper"

    @property
    def name(self) -> str:
        settings = "".join(f"-{k}{value_text(v)}" for k, v in sorted(self.params.items()))
        preset = self.preset.replace(":", "-").replace(",", "-").replace("=", "")
        return f"{self.bandit}{settings}-{preset}-seed{self.seed}"


def value_text(value: Any) -> str:
    """A parameter's value as names and labels show it: numbers as `%g`, others as JSON."""
    if isinstance(value, float | int) and not isinstance(value, bool):
        return f"{value:g}"
    return value if isinstance(value, str) else json.dumps(value, separators=(",", ":"))


def vector_text(weights: object) -> str:
    """A weight vector as names and tables show it: "(0.50, 0.30, 0.20)"."""
    return "(" + ", ".join(f"{float(w):.2f}" for w in weights) + ")"


def settable(bandit: str) -> dict[str, Any]:
    """The parameters a run of `bandit` may be given, with their defaults."""
    return {k: v for k, v in bandits.defaults(bandit).items() if k not in DERIVED}


def tunable(bandit: str) -> dict[str, float]:
    """The parameters a person tunes (those with a real-valued default), with their defaults."""
    return {k: v for k, v in settable(bandit).items() if isinstance(v, float)}


def parse_params(bandit: str, text: str) -> dict[str, Any]:
    """Parameters written `NAME=VALUE, ...` (a VALUE is a number, JSON, or a word), checked
    against what `bandit` declares; the values themselves are checked by `bandits.make`."""
    allowed = settable(bandit)
    params: dict[str, Any] = {}
    for item in re.split(r",\s*(?=[A-Za-z_]\w*\s*=)", text.strip()) if text.strip() else []:
        name, equals, value = (part.strip() for part in item.partition("="))
        if not equals or not value:
            raise ValueError(f"a bandit parameter is written NAME=VALUE, got {item!r}")
        if name not in allowed:
            raise ValueError(
                f"{bandit} takes no parameter {name!r}; its parameters: {', '.join(allowed)}"
            )
        try:
            parsed = json.loads(value)
        except json.JSONDecodeError:
            parsed = value
        if isinstance(allowed[name], float) and isinstance(parsed, int):
            parsed = float(parsed)
        params[name] = parsed
    return params


def params_text(params: dict[str, Any], width: int | None = None) -> str:
    """`NAME=VALUE, ...` by name, as `parse_params` reads it back ("" for none); None values
    are left out, and with `width` each value is cut to that many characters."""
    parts = []
    for key, value in sorted(params.items()):
        if value is None:
            continue
        text = value_text(value)
        if width is not None and len(text) > width:
            text = text[: width - 1] + "…"
        parts.append(f"{key}={text}")
    return ", ".join(parts)
