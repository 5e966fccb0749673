"""The Manual weights panel's part of the session: the weights of the skills composed, and tau.

Two skills take one number, the first skill's weight w (the second gets 1 - w), from its slider
(`set_w`) or typed (`set_typed_w`); three or more take a raw weight per skill from its slider
(`set_weight`), put on the simplex by `weights`. tau is typed (`set_tau`). Typed text is read by
`lab.gui.fields`: accepted as the number it is, or refused with a message (the field keeps the
text, the value in use stays).
"""

from __future__ import annotations

import numpy as np

from lab.gui.fields import NumberRule, number_text, read_number
from lab.gui.state import SessionState
from lab.loop.specs import vector_text

TAU = NumberRule("tau", 0.0, low_open=True)


class WeightsPanel(SessionState):
    """The weights set by hand (kept raw, shown on the simplex) and the composition's tau."""

    @property
    def weights(self) -> np.ndarray:
        """The manual weights on the simplex, one per skill in the order of `tasks`."""
        return self.raw_weights / self.raw_weights.sum()

    def weight_text(self, w: np.ndarray | None = None) -> str:
        """Weights as the page writes them: "w = 0.50" (the first skill's) for two skills,
        "w = (0.50, 0.30, 0.20)" for more; the manual weights if `w` is None."""
        w = self.weights if w is None else np.asarray(w)
        return f"w = {w[0]:.2f}" if len(w) == 2 else f"w = {vector_text(w)}"

    def set_w(self, w: float) -> None:
        """Two skills: the first skill's weight w from its slider (the second gets 1 - w)."""
        self._two_skills_w(w)
        self.changed.add("w_field")

    def set_typed_w(self, typed: str) -> str:
        """Two skills: the first skill's weight w as typed (its slider follows)."""
        first, second = self.source.names
        rule = NumberRule(f"w, the weight of {first} ({second} gets 1 - w),", 0.0, 1.0)
        w = read_number(typed, rule, self.weights[0])
        self._two_skills_w(w)
        self.changed.add("sliders")
        return f"w = {number_text(w)} in use"

    def _two_skills_w(self, w: float) -> None:
        if len(self.raw_weights) != 2:
            raise ValueError(
                f"one w is for two skills; these are {len(self.raw_weights)}: set each weight"
            )
        if not 0.0 <= w <= 1.0:  # NaN too
            self.changed.add("sliders")  # back to the weights kept
            raise ValueError(f"w must be in [0, 1], got {w:g}; it stays {self.weights[0]:.2f}")
        self.raw_weights = np.array([float(w), 1.0 - float(w)])
        self._decide()

    def set_weight(self, i: int, value: float) -> None:
        """Skill i's raw weight from its slider (the weights are then normalised to sum 1)."""
        name = self.source.names[i]
        if not 0.0 <= value <= 1.0:  # NaN too
            self.changed.add("sliders")  # back to the weights kept
            raise ValueError(
                f"the weight of {name} must be in [0, 1], got {value:g}; the agent keeps "
                f"{self.weight_text()}"
            )
        raw = self.raw_weights.copy()
        raw[i] = value
        if not raw.any():
            self.changed.add("sliders")
            shown = ", ".join(f"{w:.2f}" for w in self.weights)
            raise ValueError(f"the weights cannot all be 0; the agent keeps w = ({shown})")
        self.raw_weights = raw
        self._decide()

    def set_tau(self, typed: str | float) -> str:
        """The composition's tau, typed."""
        self.tau = read_number(typed, TAU, self.tau)
        self._decide()
        return f"tau = {number_text(self.tau)} in use"
