"""Skills: entropy-regularised Q-functions and their weighted composition (Eq. 9).

This layer knows torch and gymnasium, never `lab`.
"""

from skills.compose import check_weights, compose

__all__ = ["check_weights", "compose"]
