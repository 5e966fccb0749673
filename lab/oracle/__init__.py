"""The exact oracle: each layout's MDP solved exactly (`exact`: soft value iteration, shortest
paths, greedy play), and a learned skill scored against it (`evaluate`)."""

from lab.oracle.exact import (
    DISTANCES,
    SoftQ,
    greedy_returns,
    shortest_path_values,
    soft_value,
    soft_value_iteration,
)

__all__ = [
    "DISTANCES",
    "SoftQ",
    "greedy_returns",
    "shortest_path_values",
    "soft_value",
    "soft_value_iteration",
]
