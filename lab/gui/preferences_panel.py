"""The Preferences panel's part of the session: the object values and step cost, and the exact
oracle's mu(w) and w* under them."""

from __future__ import annotations

import numpy as np

from lab.env.game import OBJECTS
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

    def set_value(self, k: int, value: float) -> None:
        if not np.isfinite(value):
            raise ValueError(f"the value of {OBJECTS[k]} must be a finite number, got {value}")
        self.values = self.values.copy()
        self.values[k] = value
        self.preset = "custom"
        self.changed.add("preset")
        self._curve()

    def set_step_cost(self, cost: float) -> None:
        if not (np.isfinite(cost) and cost >= 0):
            raise ValueError(f"the step cost must be a finite number >= 0, got {cost}")
        self.step_cost = float(cost)
        self.preset = "custom"
        self.changed.add("preset")
        self._curve()

    def _curve(self) -> None:
        """The oracle's mu(w) and w* under the values and step cost now."""
        self.mu = self.truth.curve(self.values, self.step_cost)
        self.best = self.truth.best(self.values, self.step_cost)
        self.changed.add("curve")
