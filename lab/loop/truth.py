"""The truth about the skills a run composes: mu(w), the exact expected return of weights w, for
the policy the run actually plays, with its standard error and the weights tied for best.

`Truth` takes the skills' value maps of `n_layouts` fixed random layouts
(`lab.loop.value_maps.ValueMaps`, kept on disk), and for any weight vector w on the simplex
(two skills: (w, 1 - w), w the first skill's weight) composes them by the run's rule (Eq. 9,
or the original code's max-weighted rule) and plays the composed policy on every layout
exactly: the greedy policy step by step (`lab.loop.greedy`: the episodes of
`lab.oracle.greedy_returns`, bit for bit, faster), the Boltzmann policy as an absorbing
Markov chain (`lab.oracle.boltzmann_outcomes`). It is tabulated at the weights of
`weight_grid`: w = 0, 0.01, ..., 1 for two skills, the simplex grid of step 0.1 (the finite
bandits' arms) for more. Learned skills' maps are computed only at the cells the greedy policy
visits (about 11 of a layout's 58 over all the weights of `GRID`); the
Boltzmann policy, which may visit any cell, takes them all. Each layout l gives the
probability P_l(o) of collecting each object and the expected episode length E_l[steps]; the
expected return under any object values v and step cost c is then linear in v:

    r_l(w; v) = sum_o P_l(o) (v(o) + c) - c E_l[steps],    mu(w; v) = mean over layouts of r_l

so a context's mu(w, x) costs one dot product once the outcomes are known. The layouts are a
sample: `standard_errors` gives mu's standard error over them, and `best` the weights whose
mu is within one standard error of the best one's (of the paired difference, layout by layout):
for two skills an interval of w with its midpoint, for more the set of tied weight vectors and
their centre. On a plateau the best weight is that set, not argmax.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

import skills
from bandits.arms import weight_grid as simplex_grid
from lab.env.game import N_OBJECTS, random_layouts
from lab.loop.greedy import Greedy, totals
from lab.loop.sources import SkillSource
from lab.loop.value_maps import Cache, ValueMaps
from lab.oracle.exact import boltzmann_outcomes
from skills.compose import check_tau

GRID = np.round(np.linspace(0.0, 1.0, 101), 2)
"""The weights w of the first of two skills at which the truth is tabulated: 0, 0.01, ..., 1."""


def weight_grid(n_skills: int) -> np.ndarray:
    """The weight vectors [G, n_skills] the truth of `n_skills` skills is tabulated at: (w, 1 - w)
    for w in `GRID` for two, the simplex grid of step 0.1 (`bandits.arms.weight_grid`: 66 vectors
    for three skills, 3,003 for six) for more."""
    if n_skills == 2:
        return np.stack([GRID, 1.0 - GRID], axis=1)
    return simplex_grid(n_skills)


TRUTH_SEED = 2026
LAYOUTS = 15_000
"""The default number of layouts: mu's standard error is then <= 0.002 at every w strictly
between 0 and 1 (0.0019 under the paper preset, whose returns have a standard deviation of
0.238 over layouts; 0.0024 at w = 0 or 1, where the agent seeks one goal only)."""
GAMES_AT_ONCE = 101 * 1024
"""Games (a weight on a layout) played in one batch: every weight of `GRID` on 1,024 layouts,
or one weight on all of them (with 2,048 layouts a batch the start-up's peak was 32 MB higher,
in the same time)."""
POLICIES = ("greedy", "boltzmann")
CACHE_FORMAT = 2


@dataclass(frozen=True)
class Play:
    """How the composed agent acts, which its truth follows: greedy on the composed Q, or its
    Boltzmann policy at `tau` (None: the skills' tau), composed by `rule`."""

    policy: str = "greedy"
    tau: float | None = None
    rule: str = "eq9"

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"unknown policy {self.policy!r}; policies: {', '.join(POLICIES)}")
        if self.tau is not None:
            check_tau(self.tau)
            if self.policy != "boltzmann":
                raise ValueError(f"a policy tau ({self.tau}) is for the boltzmann policy only")
        skills.composition(self.rule)


GREEDY = Play()
"""The default: greedy on Eq. 9."""


def cache_directory() -> Path:
    """Where truths are kept between runs: $XDG_CACHE_HOME (or ~/.cache)/composition-lab."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "composition-lab" / "truth"


@dataclass(frozen=True)
class BestWeights:
    """The weights tied for best: every weight vector of the grid whose mu is within one
    standard error (of the paired difference) of the best's."""

    tied: tuple[tuple[float, ...], ...]
    """the tied weight vectors, in grid order"""
    mean_reward: float
    """mu at the best weight of the grid"""
    standard_error: float
    """mu's standard error there, over the truth's layouts"""

    @property
    def low(self) -> float:
        """The least first-skill weight tied for best (two skills: the interval's low end)."""
        return min(w[0] for w in self.tied)

    @property
    def high(self) -> float:
        return max(w[0] for w in self.tied)

    @property
    def midpoint(self) -> float:
        """The middle of [low, high]: two skills' best w."""
        return round((self.low + self.high) / 2, 4)

    @property
    def centre(self) -> tuple[float, ...]:
        """The best weight vector: (midpoint, 1 - midpoint) for two skills, the mean of the tied
        vectors for more (on the simplex, as they are)."""
        if len(self.tied[0]) == 2:
            return (self.midpoint, round(1.0 - self.midpoint, 4))
        return tuple(round(float(v), 4) for v in np.mean(self.tied, axis=0))


class Truth:
    """mu(w) of the composed policy of two or more skills, over `n_layouts` fixed random layouts;
    see the module docstring. A weight is a vector of one weight per skill on the simplex, or,
    for two skills, the first skill's weight w alone. `say` hears a line about the start-up's
    long part (the value maps, under a minute with learned skills the first time, then read
    from `cache`)."""

    def __init__(
        self,
        source: SkillSource,
        n_layouts: int = LAYOUTS,
        max_steps: int = 1000,
        play: Play = GREEDY,
        say: Callable[[str], None] = lambda line: None,
        cache: Path | None = None,
        weights: np.ndarray | None = None,
    ) -> None:
        if len(source.names) < 2:
            raise ValueError(f"runs compose two or more skills, got {list(source.names)}")
        self.n_skills = len(source.names)
        self.source_names = tuple(source.names)
        self._custom_grid = weights is not None
        self.weights = (
            np.array([self.vector(w) for w in weights])
            if self._custom_grid
            else weight_grid(self.n_skills)
        )
        """the weight vectors [G, n_skills] `curve` and `best` tabulate (`weight_grid` unless
        `weights` says otherwise, each checked by `vector`)"""
        self.layouts = random_layouts(np.random.default_rng(TRUTH_SEED), n_layouts)
        self.tau, self.max_steps, self.play = source.tau, max_steps, play
        self.policy_tau = play.tau if play.tau is not None else source.tau
        self._rule = skills.composition(play.rule)
        key = {"source": source.describe(), "names": source.names, "layouts": n_layouts}
        key |= {"format": CACHE_FORMAT, "seed": TRUTH_SEED}
        self._cache = Cache(cache, key) if cache is not None else None
        self._say, self._start = say, time.monotonic()
        self.value_maps = ValueMaps(source, self.layouts, self._cache)
        self._greedy = Greedy(self.value_maps, play.rule, self.tau, max_steps)
        if not self.value_maps.loaded:
            kept = f", then kept in {self._cache.directory.parent}" if self._cache else ""
            say(
                f"the oracle's truth: value maps of {n_layouts} layouts (once for these skills"
                f"{kept}) ..."
            )
        self._means: dict[tuple[float, ...], np.ndarray] = {}
        self.progress = 0.0
        """the share of the layouts on which the grid's weights are played so far (1.0 once
        `tabulate` is done; another thread may read it while it works)"""
        self._grid: np.ndarray | None = None  # [G, layouts, 7] float32
        self._grid_means: np.ndarray | None = None  # [G, 7]

    def tabulate(self) -> None:
        """Play every weight of the grid on every layout now (the start-up's long part, read from
        the cache once it holds it), and say when it is done."""
        self._tabulated()
        self._say(f"the oracle's truth: ready in {time.monotonic() - self._start:.1f} s")

    @property
    def maps(self) -> np.ndarray:
        """The skills' value maps of every layout [n_skills, layouts, 58, 5] (all computed)."""
        return self.value_maps.everywhere()

    def vector(self, w: float | Iterable[float]) -> np.ndarray:
        """Weights as a vector [n_skills] (two skills: a number w is (w, 1 - w)); ValueError, with
        the weights given, unless they are n_skills finite numbers >= 0 that sum to 1."""
        array = np.asarray(w, dtype=np.float64)
        if array.ndim == 0 and self.n_skills == 2:
            array = np.array([float(array), 1.0 - float(array)])
        if (
            array.shape != (self.n_skills,)
            or not np.isfinite(array).all()
            or (array < 0).any()
            or abs(array.sum() - 1.0) > 1e-9
        ):
            raise ValueError(
                f"weights {np.asarray(w).tolist()} are not {self.n_skills} numbers >= 0 summing "
                f"to 1, one per skill ({', '.join(self.source_names)})"
            )
        return array

    def per_layout(self, w: float | Iterable[float]) -> np.ndarray:
        """Each layout's outcome at weights w [layouts, 7]: P(collect o) for the six objects,
        then E[steps], of the composed policy the run plays."""
        out = np.zeros((len(self.layouts), N_OBJECTS + 1))
        for part, outcomes in self._play(self.vector(w)[None]):
            out[part] = outcomes[0]
        return out

    def _play(self, ws: np.ndarray) -> Iterator[tuple[slice, np.ndarray]]:
        """Each part of the layouts (`GAMES_AT_ONCE` games of them) and its outcomes at each
        weight vector of `ws` [K, n_skills]: [K, part, 7]; the greedy policy plays every weight
        at once (`lab.loop.greedy`), so that the cells it visits first are computed together."""
        for part in self._parts(len(ws)):
            layouts = self.layouts[part]
            out = np.zeros((len(ws), len(layouts), N_OBJECTS + 1))
            if self.play.policy == "greedy":
                steps, got = self._greedy.outcomes(ws, part)
                flat = out.reshape(-1, N_OBJECTS + 1)
                picked = got >= 0
                flat[np.flatnonzero(picked), got[picked]] = 1.0
                flat[:, N_OBJECTS] = steps
            else:
                maps = self.value_maps.everywhere()[:, part]
                for k, w in enumerate(ws):
                    q = self._rule(maps, w, self.tau)
                    shares, steps = boltzmann_outcomes(q, layouts, self.policy_tau)
                    out[k, :, :N_OBJECTS], out[k, :, N_OBJECTS] = shares, steps
            yield part, out

    def _parts(self, n_weights: int) -> Iterator[slice]:
        """The parts of the layouts that `n_weights` weights are played on together."""
        size = max(1, GAMES_AT_ONCE // n_weights)
        for start in range(0, len(self.layouts), size):
            yield slice(start, min(start + size, len(self.layouts)))

    def prepare(self, weights: Iterable[float | Iterable[float]]) -> None:
        """Play every weight not seen yet on all layouts (together)."""
        keys = {weight_key(self.vector(w)) for w in weights}
        new = sorted(keys - self._means.keys())
        if new:
            ws = np.array(new, dtype=np.float64)
            sums = np.zeros((len(new), N_OBJECTS + 1))
            if self.play.policy == "greedy":  # the same sums, of integers: exact in any order
                for part in self._parts(len(ws)):
                    sums += totals(*self._greedy.outcomes(ws, part), len(ws))
            else:
                for _, outcomes in self._play(ws):
                    sums += outcomes.sum(axis=1)
            self._means.update(zip(new, sums / len(self.layouts), strict=True))

    def outcomes(self, w: float | Iterable[float]) -> tuple[np.ndarray, float]:
        """P(collect object o) [6] and E[steps] of the composed policy at weights w."""
        key = weight_key(self.vector(w))
        if key not in self._means:
            self.prepare([key])
        means = self._means[key]
        return means[:N_OBJECTS], float(means[N_OBJECTS])

    def mean_return(
        self, w: float | Iterable[float], values: np.ndarray, step_cost: float
    ) -> float:
        shares, steps = self.outcomes(w)
        return float(shares @ (values + step_cost) - step_cost * steps)

    def _tabulated(self) -> tuple[np.ndarray, np.ndarray]:
        """Every weight of the grid: its outcomes' means [G, 7] (float64) and each layout's
        [G, layouts, 7] (float32, which holds a greedy game's counts and steps exactly; their
        returns are summed in float64, `_returns`). Computed once, kept in the cache."""
        if self._grid is None:
            grid = [self.weights.tolist()] if self._custom_grid else []
            play = json.dumps([asdict(self.play), self.max_steps, *grid]).encode()
            name = "grid-" + hashlib.sha256(play).hexdigest()[:16]
            means = self._cache.load(f"{name}-means") if self._cache else None
            grid = self._cache.load(f"{name}-layouts") if self._cache else None
            if means is None or grid is None:
                sums = np.zeros((len(self.weights), N_OBJECTS + 1))
                shape = (len(self.weights), len(self.layouts), N_OBJECTS + 1)
                grid = np.zeros(shape, dtype=np.float32)
                for part, outcomes in self._play(self.weights):
                    sums += outcomes.sum(axis=1)
                    grid[:, part] = outcomes
                    self.progress = part.stop / len(self.layouts)
                means = sums / len(self.layouts)
                if self._cache:
                    self._cache.save(f"{name}-layouts", grid)
                    self._cache.save(f"{name}-means", means)
                self.value_maps.keep()
            self._grid_means, self._grid, self.progress = means, grid, 1.0
            self._means.update((weight_key(w), m) for w, m in zip(self.weights, means, strict=True))
        return self._grid_means, self._grid

    @staticmethod
    def _costs(values: np.ndarray, step_cost: float) -> np.ndarray:
        """u with r = outcomes . u: each object's value plus the step cost, then -step cost."""
        return np.append(np.asarray(values, dtype=np.float64) + step_cost, -step_cost)

    def curve(self, values: np.ndarray, step_cost: float) -> np.ndarray:
        """mu at every weight of the grid (`weights`): one product with the tabulated outcomes."""
        means, _ = self._tabulated()
        return means @ self._costs(values, step_cost)

    def _returns(self, values: np.ndarray, step_cost: float) -> np.ndarray:
        """Every layout's return at every weight of the grid [weights, layouts], in float64,
        one outcome at a time: the same on every machine, and equal wherever two weights'
        outcomes are (a BLAS product in float32 rounds rows differently from one CPU to
        another, and moved the weights tied within a standard error)."""
        _, grid = self._tabulated()
        costs = self._costs(values, step_cost)
        returns, term = np.zeros(grid.shape[:2]), np.empty(grid.shape[:2])
        for k, cost in enumerate(costs.tolist()):
            np.multiply(grid[:, :, k], cost, out=term, dtype=np.float64)
            returns += term
        return returns

    def standard_errors(self, values: np.ndarray, step_cost: float) -> np.ndarray:
        """mu's standard error over the layouts at every weight of the grid."""
        returns = self._returns(values, step_cost)
        return returns.std(axis=1, ddof=1) / np.sqrt(returns.shape[1])

    def best_mean_reward(self, values: np.ndarray, step_cost: float) -> float:
        """The best mu on the grid (what regret is counted against)."""
        return float(self.curve(values, step_cost).max())

    def best(self, values: np.ndarray, step_cost: float) -> BestWeights:
        """The weights tied for best (see `BestWeights`)."""
        mu = self.curve(values, step_cost)
        returns = self._returns(values, step_cost)
        top = int(mu.argmax())
        behind = returns[top] - returns  # [weights, layouts]: the best's lead, layout by layout
        se = behind.std(axis=1, ddof=1) / np.sqrt(returns.shape[1])
        tied = self.weights[mu.max() - mu <= se + 1e-12]
        level_se = returns[top].std(ddof=1) / np.sqrt(returns.shape[1])
        return BestWeights(
            tuple(weight_key(w) for w in tied),
            float(mu[top]),
            float(level_se),
        )


def weight_key(w: np.ndarray) -> tuple[float, ...]:
    """A weight vector as the outcome table keys it: each weight to 12 significant digits, so
    that w and a float-noise copy share a row while a weight of 1e-40 stays apart from 0."""
    return tuple(float(f"{float(v):.12g}") for v in w)
