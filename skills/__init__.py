"""Skills: entropy-regularised Q-functions learned from pixels, and their composition (Eq. 9).

    skill = skills.load("purple_circle")     # a shipped skill (tau=0.05 unless given), or a path
    skill.q(obs)                             # uint8 [B, 84, 84, 3] -> Q-values [B, 5]
    skills.compose(qs, w, tau)               # Eq. 9 over a stack of Q-values

This layer knows torch and gymnasium, never `lab`: `skills.train` learns on any batched pixel env.
"""

from skills.compose import RULE_NAMES, RULES, check_weights, compose, composition, max_weighted
from skills.library import (
    DEFAULT_TAU,
    Skill,
    check_compatible,
    compose_skills,
    load,
    save,
    shipped,
    shipped_taus,
)
from skills.network import Architecture, CellQNetwork
from skills.threads import use_threads
from skills.train import TrainSettings, train

__all__ = [
    "DEFAULT_TAU",
    "RULES",
    "RULE_NAMES",
    "Architecture",
    "CellQNetwork",
    "Skill",
    "TrainSettings",
    "check_compatible",
    "check_weights",
    "compose",
    "compose_skills",
    "composition",
    "load",
    "max_weighted",
    "save",
    "shipped",
    "shipped_taus",
    "train",
    "use_threads",
]
