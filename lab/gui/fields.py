"""The page's typed numbers, read on the server: `read_number` takes what a person typed (the
text of a field) or a number, and gives the value to use, or refuses it with a ValueError that
quotes what was typed, says what is allowed, and what stays in use.

A browser's number box changes what it is given (viser's turns `1e3` into 13, a minimum turns
-1 into 0, `abc` into nothing), so the page's number fields are text fields, and this is the
only place their text becomes a number: never coerced, only accepted or refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

MAX_SEED = 2**32 - 1
"""The largest seed the page takes, as the commands do (`lab.commands.settings.MAX_SEED`, which
the GUI may not import; a test checks they agree)."""
MAX_ITERATIONS = 10**8
"""The most iterations a run started in the page takes (`lab.commands.settings.MAX_ITERATIONS`)."""


@dataclass(frozen=True)
class NumberRule:
    """What a field accepts: a finite number (a whole one if `whole`) in [low, high], or above
    `low` only (`low_open`)."""

    what: str
    """the field, as a message names it ("tau", "the step cost", ...)"""
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    whole: bool = False

    def allowed(self) -> str:
        """What the rule accepts, in words."""
        kind = "a whole number" if self.whole else "a finite number"
        low, high = math.isfinite(self.low), math.isfinite(self.high)
        lowest, highest = (
            number_text(self.low) if low else "",
            number_text(self.high) if high else "",
        )
        if low and high and not self.low_open:
            return f"{kind} in [{lowest}, {highest}]"
        above = f"> {lowest}" if self.low_open else f">= {lowest}"
        bounds = [above] * low + [f"<= {highest}"] * high
        return f"{kind} {' and '.join(bounds)}".strip()

    def read(self, typed: str | float, then: str) -> float:
        """The number `typed` is, if the rule accepts it; else ValueError ending with `then`
        (what happens instead: "it stays 0.05")."""
        text = typed.strip() if isinstance(typed, str) else repr(typed)
        try:
            value = float(text) if isinstance(typed, str) else float(typed)
        except (TypeError, ValueError):
            value = math.nan
        ok = (
            math.isfinite(value)
            and (value > self.low if self.low_open else value >= self.low)
            and value <= self.high
            and (not self.whole or value.is_integer())
        )
        if not ok:
            got = repr(text) if text else "nothing"
            raise ValueError(f"{self.what} takes {self.allowed()}, got {got}; {then}")
        return value


def read_number(typed: str | float, rule: NumberRule, stays: float) -> float:
    """`rule.read`, saying that `stays`, the value in use, stays."""
    return rule.read(typed, f"it stays {number_text(stays)}")


def read_whole(typed: str | float, rule: NumberRule, stays: float) -> int:
    """`read_number` for a rule of whole numbers, as an int."""
    return int(read_number(typed, rule, stays))


def number_text(value: float) -> str:
    """A number as the page shows it back: `1000`, `0.05`, `1e-06` (Python's shortest repr of
    the float, an integer without its `.0`)."""
    value = float(value)
    return str(int(value)) if value.is_integer() and abs(value) < 1e15 else repr(value)
