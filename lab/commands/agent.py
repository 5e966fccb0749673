"""The settings of every command that plays the composed agent (`lab run`, `lab sweep`,
`lab gui`): which skills, at which tau, composed by which rule, acting by which policy, and the
truth its regret is counted against (which follows the same policy and rule)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

from lab.commands.settings import MAX_LAYOUTS, MAX_STEPS, check_ranges
from lab.env.game import check_tasks

if TYPE_CHECKING:
    from lab.loop.sources import SkillSource
    from lab.loop.truth import Play, Truth

TASKS = ("purple_circle", "beige_square")
"""The skills composed by default: `lab.loop.sources.SKILLS` (a test checks they agree)."""
LAYOUTS = 15_000
"""The truth's default layouts: `lab.loop.truth.LAYOUTS` (a test checks they agree), written
here so that `--help` need not load torch."""


@dataclass(frozen=True)
class SkillSettings:
    """The skills composed and the truth about them."""

    skills: str = "shipped"
    """the skills: shipped (the learned DQN skills), oracle (their exact Q), or a directory"""
    tasks: str = field(default=",".join(TASKS), metadata={"metavar": "TASK,TASK,..."})
    """the skills composed, two or more of purple_circle, purple_square, beige_circle,
    beige_square, blue_circle, blue_square, in the order of their weights"""
    tau: float | None = field(default=None, metadata={"range": (0.001, 10.0)})
    """the skills' entropy temperature: the oracle's at any tau, the shipped skills' at 0.05
    (the default) or 0.1; a directory's skills must have been trained at it"""
    truth_layouts: int = field(default=LAYOUTS, metadata={"range": (2, MAX_LAYOUTS)})
    """fixed random layouts behind the oracle's expected returns (kept on disk between runs; at
    least 2, which a standard error needs)"""
    max_steps: int = field(default=1000, metadata={"range": (1, MAX_STEPS)})
    """step limit of an episode"""
    compose: Literal["eq9", "max-weighted"] = "eq9"
    """the composition rule: eq9 (the paper's Eq. 9), or max-weighted (max_i w_i Q_i, the
    original code's rule, which is NOT Eq. 9)"""

    def __post_init__(self) -> None:
        check_ranges(self)  # every field with a range, a subclass's too
        check_tasks(self.task_names())

    def task_names(self) -> tuple[str, ...]:
        """The skills composed, in the order of their weights."""
        return tuple(name.strip() for name in self.tasks.split(","))

    def play(self) -> Play:
        """Greedy on the composition rule."""
        from lab.loop.truth import Play

        return Play(rule=self.compose)

    def open_source(self) -> SkillSource:
        """The skills (`lab.loop.sources.load_source`)."""
        from lab.loop.sources import load_source

        return load_source(self.skills, self.tau, self.task_names())

    def open_truth(self, source: SkillSource, say: Callable[[str], None] = print) -> Truth:
        """The truth about `source` for this play, kept in the user's cache between runs."""
        from lab.loop.truth import Truth, cache_directory

        truth = Truth(
            source, self.truth_layouts, self.max_steps, self.play(), say, cache_directory()
        )
        truth.tabulate()
        return truth


@dataclass(frozen=True)
class AgentSettings(SkillSettings):
    """The composed agent (its rule and policy) and its truth."""

    policy: Literal["greedy", "boltzmann"] = "greedy"
    """act greedily on the composed Q, or sample its Boltzmann policy"""
    policy_tau: float | None = field(default=None, metadata={"range": (0.0001, 100.0)})
    """the Boltzmann policy's temperature (default: the skills' tau)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.policy_tau is not None and self.policy != "boltzmann":
            raise ValueError(f"--policy-tau {self.policy_tau} is for --policy boltzmann only")

    def play(self) -> Play:
        """This rule and policy."""
        from lab.loop.truth import Play

        return Play(self.policy, self.policy_tau, self.compose)
