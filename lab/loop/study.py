"""The map of weighted composition: where the best weight w is a real question, exactly.

For two skills (collect the purple circle, collect the beige square) and the preference
v = (1, 1 - dv) for them (the other objects -1, a step 0.1: the `unequal:dv=DV` preset; dv = 0
is `paper`), each cell of the grid tau x dv x policy (greedy, Boltzmann) x rule (Eq. 9,
max-weighted) x skills (the oracle's at every tau, the shipped DQN skills at the taus the library
holds) gets, from the exact truth (`lab.loop.truth.Truth`: every layout played exactly, no
bandit, no sampling of episodes) on `layouts` fixed layouts:

    best        the best mean return mu* on the weight grid (see below)
    w*          the best weight, the middle of the weights tied with it (within one standard
                error of the paired difference), and that tie interval [low, high]
    shift       tau * log(w* / (1 - w*)): what Eq. 9's weights add to Q_1 - Q_2, the middle of
                the tied weights' shifts under Eq. 9
    gap_half    mu* - mu(0.5): what finding w* earns over the equal weights
    gap_edge    mu* - max(mu(0), mu(1)), the better edge: under Eq. 9 what composing earns
                over the better single skill (an edge is the skill alone); under max-weighted
                an edge is max(Q, 0) of one skill, whose ties loop where Q < 0
    wrong       the skills' own wrong-pickup rate: the share of episodes in which a skill alone
                (w = 1 or 0, Eq. 9: the skill itself) collects an object not its goal, the mean
                of the two; a greedy oracle skill has none, a Boltzmann one more as tau grows

The weight grid of max-weighted, which scales Q by w, is w = 0, `weight_step`, ..., 1. Eq. 9
adds tau log w_i to Q_i, so a weight matters through its shift tau log(w / (1 - w)), and where
it matters at small tau the best weight lies very near 0 or 1 (0.99 at tau 0.05, 0.99995 at tau
0.01 for a shift of 0.1): Eq. 9's grid adds the weights of the shifts s = +-`shift_step`, ...,
+-1, w = 1 / (1 + exp(-s / tau)), to the linear one.

"Find the best w" is a real question in a cell where both gaps are at least `MIN_GAP` and the
skills' wrong pickups at most `MAX_WRONG` (`Cell.question`). The value maps of a (skills, tau)
pair are computed once and serve its four (policy, rule) pairs and every dv (mu is linear in v);
the pairs are independent, so they are spread over `workers` processes, with the same cells
whatever the number.
"""

from __future__ import annotations

import math
import multiprocessing
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field

import numpy as np

import skills
from lab.env.game import OBJECTS, random_layouts
from lab.loop.preferences import Preference
from lab.loop.sources import SKILLS, SkillSource, load_source
from lab.loop.truth import POLICIES, TRUTH_SEED, Play, Truth, weight_key
from skills.compose import check_tau

TAUS = (0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.15, 0.2, 0.3, 0.5, 0.7, 1.0)
"""The default temperatures: about log-spaced from 0.01 to 1, through the shipped 0.05 and 0.1."""
DVS = (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.75, 1.0, 1.5, 2.0)
"""The default value asymmetries dv (v(beige square) = 1 - dv), from 0 to 2, finer below 0.5,
where the best weight leaves the edge."""
RULES = ("eq9", "max-weighted")
MAX_SHIFT = 1.0
"""The largest shift tau log(w / (1 - w)) that Eq. 9's grid adds (the game's rewards lie in
-1..1)."""
MIN_GAP = 0.02
MAX_WRONG = 0.05
SOURCES = ("oracle", "dqn")


@dataclass(frozen=True)
class StudyGrid:
    """What the map covers; ValueError naming the value for anything it cannot compute."""

    taus: tuple[float, ...] = TAUS
    dvs: tuple[float, ...] = DVS
    policies: tuple[str, ...] = POLICIES
    rules: tuple[str, ...] = RULES
    layouts: int = 1000
    weight_step: float = 0.05
    """step of the linear weight grid (both rules)"""
    shift_step: float = 0.1
    """step of the shifts s in -1..1 whose weights Eq. 9's grid adds"""
    dqn: bool = True
    """also the shipped DQN skills, at the taus of the grid the library holds"""

    def __post_init__(self) -> None:
        for name, values in (("taus", self.taus), ("dvs", self.dvs)):
            if not values or len(set(values)) != len(values):
                raise ValueError(f"{name} must be distinct numbers, at least one; got {values}")
        for tau in self.taus:
            check_tau(tau)
        for dv in self.dvs:
            Preference(f"unequal:dv={dv!r}", 0)
        for policy in self.policies:
            Play(policy=policy)
        for rule in self.rules:
            Play(rule=rule)
        if not self.policies or not self.rules:
            raise ValueError("a study needs at least one policy and one rule")
        steps = 1 / self.weight_step if self.weight_step > 0 else math.inf
        if not (math.isfinite(steps) and abs(steps - round(steps)) < 1e-9 and steps >= 2):
            raise ValueError(
                f"the weight step must divide 1 into 2 or more equal parts (0.05, 0.1, 0.25, "
                f"0.5, ...), got {self.weight_step}"
            )
        if not (math.isfinite(self.shift_step) and 0 < self.shift_step <= MAX_SHIFT):
            raise ValueError(
                f"the shift step must be > 0 and <= {MAX_SHIFT}, got {self.shift_step}"
            )
        if not 2 <= self.layouts <= 100_000:
            raise ValueError(f"a study's layouts must be 2..100000, got {self.layouts}")

    def weights(self, rule: str, tau: float) -> np.ndarray:
        """The weight vectors (w, 1 - w) [G, 2] of `rule` at `tau`, by increasing w (see the
        module docstring); each 1 - w computed as itself, not as a difference, so that a weight
        of 1e-40 stays what it is."""
        steps = round(1 / self.weight_step)
        linear = np.arange(steps + 1) / steps
        vectors = {weight_key(v): v for v in np.stack([linear, 1.0 - linear], axis=1)}
        if rule == "eq9":
            n = int(MAX_SHIFT / self.shift_step + 1e-9)
            shifts = self.shift_step * np.arange(-n, n + 1)
            z = shifts / tau
            both = np.stack([1 / (1 + np.exp(-z)), 1 / (1 + np.exp(z))], axis=1)
            vectors |= {weight_key(v): v for v in both}
        return np.array(sorted(vectors.values(), key=lambda v: (v[0], -v[1])))

    def pairs(self) -> list[tuple[str, float]]:
        """The (skills, tau) pairs to compute: the oracle at every tau, then the DQN skills at
        the taus the library holds."""
        shipped = [t for t in self.taus if any(math.isclose(t, s) for s in skills.shipped_taus())]
        return [("oracle", t) for t in self.taus] + [("dqn", t) for t in shipped if self.dqn]


@dataclass(frozen=True)
class Cell:
    """One cell of the map (see the module docstring for each number)."""

    skills: str
    tau: float
    dv: float
    policy: str
    rule: str
    best: float
    w_star: float
    low: float
    high: float
    shift: float
    """tau * log(w* / (1 - w*)), +-inf at an edge"""
    mu_half: float
    mu_edges: tuple[float, float]
    """mu(0) and mu(1): the beige square's skill alone, and the purple circle's"""
    wrong: float
    standard_error: float
    """mu*'s standard error over the layouts"""
    gap_half: float = field(init=False)
    gap_edge: float = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "gap_half", self.best - self.mu_half)
        object.__setattr__(self, "gap_edge", self.best - max(self.mu_edges))

    @property
    def log_odds(self) -> float:
        """log(w* / (1 - w*)), exactly (from the shift), +-inf at an edge."""
        return self.shift / self.tau

    @property
    def question(self) -> bool:
        """Whether finding the best w is a real question here (see `MIN_GAP`, `MAX_WRONG`)."""
        return self.gap_half >= MIN_GAP and self.gap_edge >= MIN_GAP and self.wrong <= MAX_WRONG

    def to_dict(self) -> dict:
        return {**asdict(self), "mu_edges": list(self.mu_edges), "question": self.question}


def wrong_pickups(truth: Truth) -> float:
    """The mean share of episodes in which a skill alone collects an object not its goal."""
    goals = [OBJECTS.index(name) for name in truth.source_names]
    wrong = []
    for k, goal in enumerate(goals):
        alone = np.eye(len(goals))[k]
        shares, _ = truth.outcomes(alone)
        wrong.append(float(shares.sum() - shares[goal]))
    return float(np.mean(wrong))


class TabledSkills:
    """Skills whose value maps of the truth's layouts are computed once, all cells at once, and
    then serve every truth of a (skills, tau) pair (a `SkillSource`)."""

    per_cell = False

    def __init__(self, source: SkillSource, n_layouts: int) -> None:
        self.names, self.tau, self._source = source.names, source.tau, source
        self._layouts = random_layouts(np.random.default_rng(TRUTH_SEED), n_layouts)
        self._maps = source.maps(self._layouts)

    def q(self, frames: np.ndarray, layouts: np.ndarray) -> np.ndarray:
        return self._source.q(frames, layouts)

    def maps(self, layouts: np.ndarray) -> np.ndarray:
        if not np.array_equal(layouts, self._layouts):
            raise ValueError("these skills' maps are tabled for the truth's layouts only")
        return self._maps

    maps_to_show = maps

    def forget(self) -> None:
        """Nothing to forget: the maps are those of the truth's fixed layouts."""

    def describe(self) -> dict:
        return self._source.describe()


def shifts(tied: np.ndarray, tau: float) -> np.ndarray:
    """tau * log(w_1 / w_2) of weight vectors [k, 2] (+-inf at the edges)."""
    with np.errstate(divide="ignore"):
        return tau * (np.log(tied[:, 0]) - np.log(tied[:, 1]))


def best_weight(tied: tuple[tuple[float, ...], ...], tau: float, rule: str) -> tuple[float, float]:
    """w* and its shift: the middle of the tied weights, in w for max-weighted, in shift for Eq.
    9 (where the tied weights reach an edge, w* is that edge; where they reach both, 0.5)."""
    vectors = np.array(tied)
    if rule != "eq9":
        w = (vectors[:, 0].min() + vectors[:, 0].max()) / 2
        return weight_key([w])[0], float(shifts(np.array([[w, 1.0 - w]]), tau)[0])
    tied_shifts = shifts(vectors, tau)
    low, high = tied_shifts.min(), tied_shifts.max()
    if np.isinf(low) and np.isinf(high):
        middle = 0.0 if low < high else low
    else:
        middle = low if np.isinf(low) else high if np.isinf(high) else (low + high) / 2
    with np.errstate(over="ignore"):
        return weight_key([1 / (1 + np.exp(-middle / tau))])[0], float(middle)


def pair_cells(grid: StudyGrid, kind: str, tau: float) -> list[Cell]:
    """Every cell of one (skills, tau) pair."""
    loaded = load_source("oracle" if kind == "oracle" else "shipped", tau=tau, names=SKILLS)
    source = TabledSkills(loaded, grid.layouts)
    cells, wrong = [], {}
    for policy in grid.policies:
        for rule in grid.rules:
            play = Play(policy=policy, rule=rule)
            truth = Truth(source, grid.layouts, play=play, weights=grid.weights(rule, tau))
            truth.tabulate()
            if policy not in wrong:  # the skills alone: the same under either rule
                wrong[policy] = wrong_pickups(
                    truth if rule == "eq9" else Truth(source, grid.layouts, play=Play(policy))
                )
            ws = truth.weights[:, 0]
            half, edges = int(np.argmin(abs(ws - 0.5))), (0, len(ws) - 1)
            for dv in grid.dvs:
                preference = Preference(f"unequal:dv={dv!r}", 0)
                values, cost = preference.values(), preference.step_cost
                mu = truth.curve(values, cost)
                best = truth.best(values, cost)
                w_star, shift = best_weight(best.tied, tau, rule)
                cells.append(
                    Cell(
                        skills=kind,
                        tau=tau,
                        dv=dv,
                        policy=policy,
                        rule=rule,
                        best=float(mu.max()),
                        w_star=w_star,
                        low=best.low,
                        high=best.high,
                        shift=shift,
                        mu_half=float(mu[half]),
                        mu_edges=(float(mu[edges[0]]), float(mu[edges[1]])),
                        wrong=wrong[policy],
                        standard_error=best.standard_error,
                    )
                )
    return cells


def study_map(
    grid: StudyGrid, workers: int = 1, done: Callable[[str, float], None] = lambda k, t: None
) -> list[Cell]:
    """Every cell of the grid, in the order of `grid.pairs()`; `done(skills, tau)` hears each
    pair as it is finished (in any order)."""
    tasks = [(grid, kind, tau) for kind, tau in grid.pairs()]
    results: dict[tuple[str, float], list[Cell]] = {}
    for (kind, tau), cells in _computed(tasks, workers):
        results[kind, tau] = cells
        done(kind, tau)
    return [cell for pair in grid.pairs() for cell in results[pair]]


def _computed(
    tasks: list[tuple[StudyGrid, str, float]], workers: int
) -> Iterator[tuple[tuple[str, float], list[Cell]]]:
    if workers <= 1:
        for task in tasks:
            yield task[1:], pair_cells(*task)
        return
    # Spawned, not forked: a forked child of a process that has run torch can hang.
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = {pool.submit(pair_cells, *task): task[1:] for task in tasks}
        for future in as_completed(futures):
            yield futures[future], future.result()
