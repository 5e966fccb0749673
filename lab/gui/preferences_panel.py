"""The Preferences panel's part of the session: the object values and step cost, and the exact
oracle's mu and w* under them: mu at every weight vector of the truth's grid (`truth.weights`;
for two skills the curve mu(w) on w = 0, 0.01, ..., 1), and at the manual weights (`oracle_at`),
with their standard errors over the truth's layouts."""

from __future__ import annotations

import numpy as np

from lab.env.game import OBJECTS
from lab.gui.fields import NumberRule, number_text, read_number
from lab.gui.state import SessionState
from lab.loop.preferences import Preference

PREFERENCE_PRESETS = (
    "paper",
    "paper-contextual",
    "unequal:dv=0.05",
    "unequal:dv=0.2",
    "contextual-positive",
    "custom",
)
"""The page's presets (`lab.loop.preferences`; the contextual ones follow the Context panel's
x), and custom: values or step cost edited by hand."""


STEP_COST = NumberRule("the step cost", 0.0)
KEPT_OUTCOMES = 16
"""Weight vectors off the grid whose per-layout outcomes `oracle_at` keeps (each [layouts, 7])."""


class PreferencesPanel(SessionState):
    """A preset, or values and a step cost edited by hand (which makes the preset custom)."""

    def set_preset(self, preset: str) -> None:
        if preset not in PREFERENCE_PRESETS:
            raise ValueError(
                f"preset must be one of {', '.join(PREFERENCE_PRESETS)}, got {preset!r}"
            )
        self.preset = preset
        if preset != "custom":
            preference = Preference(preset, self.pref_seed)
            self.values = preference.values(self.context if preference.contextual else None)
            self.step_cost = preference.step_cost
        self.changed.add("prefs")
        self._curve()

    def set_value(self, k: int, typed: str | float) -> str:
        """v(o) of object k, typed (the preset becomes custom)."""
        value = read_number(typed, NumberRule(f"v({OBJECTS[k]})"), self.values[k])
        self.values = self.values.copy()
        self.values[k] = value
        self.preset = "custom"
        self.changed.add("preset")
        self._curve()
        return f"v({OBJECTS[k]}) = {number_text(value)} in use"

    def set_step_cost(self, typed: str | float) -> str:
        """The cost of a step, typed (the preset becomes custom)."""
        self.step_cost = read_number(typed, STEP_COST, self.step_cost)
        self.preset = "custom"
        self.changed.add("preset")
        self._curve()
        return f"step cost = {number_text(self.step_cost)} in use"

    def oracle_at(self, w: np.ndarray) -> tuple[float, float]:
        """mu at weights w (on the simplex) under the values and step cost now, and its standard
        error over the truth's layouts: the grid's numbers where w is on it, else w played on
        every layout exactly (the outcomes kept, so a preference's change costs a product)."""
        w = self.truth.vector(w)
        rows = np.flatnonzero(np.abs(self.truth.weights - w).max(axis=1) < 1e-9)
        if rows.size:
            return float(self.mu[rows[0]]), float(self.mu_se[rows[0]])
        key = tuple(np.round(w, 12))
        if key not in self._outcomes:
            if len(self._outcomes) >= KEPT_OUTCOMES:
                self._outcomes.clear()
            self._outcomes[key] = self.truth.per_layout(w)
        costs = np.append(self.values + self.step_cost, -self.step_cost)
        returns = self._outcomes[key] @ costs
        spread = returns.std(ddof=1) if len(returns) > 1 else 0.0
        return float(returns.mean()), float(spread / np.sqrt(len(returns)))

    def _curve(self) -> None:
        """The oracle's mu, its standard errors and w* under the values and step cost now (None
        while there is no truth yet)."""
        self.changed.add("curve")
        if self.truth is None:
            self.mu = self.mu_se = self.best = None
            return
        self.mu = self.truth.curve(self.values, self.step_cost)
        self.mu_se = self.truth.standard_errors(self.values, self.step_cost)
        self.best = self.truth.best(self.values, self.step_cost)
