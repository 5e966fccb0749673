"""The Manual weights panel's part of the session: a weight per skill, and tau."""

from __future__ import annotations

import numpy as np

from lab.gui.state import SessionState


class WeightsPanel(SessionState):
    """The weights set by hand (kept raw, shown on the simplex) and the composition's tau."""

    @property
    def weights(self) -> np.ndarray:
        """The manual weights on the simplex."""
        return self.raw_weights / self.raw_weights.sum()

    def set_weight(self, i: int, value: float) -> None:
        raw = self.raw_weights.copy()
        raw[i] = value
        if not 0.0 <= value <= 1.0:
            self.changed.add("sliders")  # back to the weights kept
            raise ValueError(f"a skill's weight must be in [0, 1], got {value}")
        if not raw.any():
            self.changed.add("sliders")
            shown = ", ".join(f"{w:.2f}" for w in self.weights)
            raise ValueError(f"the weights cannot all be 0; the agent keeps w = ({shown})")
        self.raw_weights = raw
        self._decide()

    def set_tau(self, tau: float) -> None:
        if not (np.isfinite(tau) and tau > 0):
            raise ValueError(f"tau must be a finite number > 0, got {tau}; it stays {self.tau:g}")
        self.tau = float(tau)
        self._decide()
