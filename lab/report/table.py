"""The one results table: a row per setting (preset, bandit, params), its seeds the replicates.

`lab sweep` (results.md, results.json) and `lab report` (report.md) both write it, from the same
rows (`lab.loop.results.RunResult`: a sweep's runs in memory, or runs read back from their
recordings), with the same columns and number formats. Values are mean ± std across seeds
(numpy's std, ddof 0) of each run's last iteration.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import numpy as np

import bandits
from lab.loop.results import RunResult
from lab.loop.specs import params_text, tunable, vector_text

T = TypeVar("T")
SettingKey = tuple[str, str, str, str]
"""(preset, bandit, params as sorted JSON, what else makes replicates as sorted JSON)."""
DIGITS = {
    "mean_reward": 4,
    "regret": 2,
    "regret_first": 4,
    "regret_last": 4,
    "estimate": 3,
    "mean_weight": 3,
}
"""The decimals each column shows."""


def setting_key(
    preset: str, bandit: str, params: dict[str, Any], replicates: dict[str, Any]
) -> SettingKey:
    return (
        preset,
        bandit,
        json.dumps(params, sort_keys=True),
        json.dumps(replicates, sort_keys=True),
    )


def by_setting(
    items: Iterable[T], result: Callable[[T], RunResult], paper: bool = False
) -> list[tuple[SettingKey, list[T]]]:
    """Items grouped by the setting of their run's `result`: settings in the order first seen,
    or with `paper` in the paper's order (presets, then bandits as Table 1 lists them)."""
    groups: dict[SettingKey, list[T]] = {}
    for item in items:
        r = result(item)
        key = setting_key(r.preset, r.bandit, r.params, r.replicates)
        groups.setdefault(key, []).append(item)
    keys = sorted(groups, key=paper_order) if paper else list(groups)
    return [(key, groups[key]) for key in keys]


def paper_order(key: SettingKey) -> tuple:
    """Presets, then bandits as Table 1 lists them, then params (numbers by value)."""
    preset, bandit, params, replicates = key
    order = {name: i for i, name in enumerate(bandits.NAMES)}
    values = [
        (k, (0, v, "") if isinstance(v, int | float) else (1, 0, json.dumps(v)))
        for k, v in sorted(json.loads(params).items())
    ]
    return preset, order.get(bandit, len(order)), bandit, values, replicates


def shown_params(bandit: str, params: dict[str, Any]) -> dict[str, Any]:
    """The params a label names: the tunable ones, and any other not at its default."""
    defaults, tuned = bandits.defaults(bandit), tunable(bandit)

    def as_json(value: Any) -> str:
        return json.dumps(value, sort_keys=True)

    return {
        key: value
        for key, value in params.items()
        if key in tuned
        or (key in defaults and key != "n_skills" and as_json(value) != as_json(defaults[key]))
    }


@dataclass(frozen=True)
class Setting(Generic[T]):
    """The runs of one setting (their results, or their recordings): seeds replicate."""

    preset: str
    bandit: str
    params: dict[str, Any]
    replicates: dict[str, Any]
    """what else its runs share (`lab.loop.results.replicate_settings`)"""
    runs: tuple[T, ...]

    @property
    def key(self) -> SettingKey:
        return setting_key(self.preset, self.bandit, self.params, self.replicates)

    def label(self, varying: tuple[str, ...] = ()) -> str:
        """The params a label names (— for none), then the `varying` replicate settings."""
        text = params_text(shown_params(self.bandit, self.params), width=24) or "—"
        named = {key: self.replicates.get(key) for key in varying}
        return f"{text} · {params_text(named, width=24)}" if varying else text


@dataclass(frozen=True)
class SettingResults(Setting[RunResult]):
    """The results of one setting's runs: the table's row."""

    def values(self, column: str) -> np.ndarray:
        """Each run's value of a column, runs without one left out."""
        values = [getattr(run, column) for run in self.runs]
        return np.array([v for v in values if v is not None], dtype=np.float64)

    def stat(self, column: str) -> list[float] | None:
        """[mean, std] across the runs (None if no run has the column)."""
        values = self.values(column)
        return [float(np.mean(values)), float(np.std(values))] if len(values) else None

    def cell(self, column: str) -> str:
        stat, digits = self.stat(column), DIGITS[column]
        return "—" if stat is None else f"{stat[0]:.{digits}f} ± {stat[1]:.{digits}f}"

    def as_json(self) -> dict[str, Any]:
        """The setting's row of a sweep's results.json."""
        row: dict[str, Any] = {
            "preset": self.preset,
            "bandit": self.bandit,
            "params": self.runs[0].params,
            "seeds": [run.seed for run in self.runs],
            "iterations": self.runs[0].done,
        }
        for column in ("mean_reward", "regret", "estimate"):
            row[column] = self.stat(column)
        row["best_weight"] = self.runs[0].best_weight
        return row


def settings_of(results: Iterable[RunResult], paper: bool = False) -> list[SettingResults]:
    """The runs grouped into settings (see `by_setting`)."""
    return [
        SettingResults(
            runs[0].preset, runs[0].bandit, runs[0].params, runs[0].replicates, tuple(runs)
        )
        for _, runs in by_setting(results, lambda r: r, paper)
    ]


def varying(settings: Iterable[Setting]) -> tuple[str, ...]:
    """The replicate settings that differ between the settings (labels name them)."""
    values: dict[str, set[str]] = {}
    for s in settings:
        for key, value in s.replicates.items():
            values.setdefault(key, set()).add(json.dumps(value, sort_keys=True))
    return tuple(key for key, seen in values.items() if len(seen) > 1)


def best_settings(settings: list[SettingResults]) -> list[SettingResults]:
    """Each bandit's setting of highest final mean reward (mean across seeds), among the
    settings of its preset and replicate settings."""
    best: dict[tuple[str, str, str], SettingResults] = {}
    for s in settings:
        among = (s.preset, s.bandit, s.key[3])
        held = best.get(among)
        if held is None or s.stat("mean_reward")[0] > held.stat("mean_reward")[0]:
            best[among] = s
    return list(best.values())


def seeds_text(seeds: list[int]) -> str:
    """`count (0-9, 12)`: consecutive seeds as ranges, and any seed run more than once."""
    streaks: list[list[int]] = []
    for seed in sorted(set(seeds)):
        if streaks and seed == streaks[-1][-1] + 1:
            streaks[-1].append(seed)
        else:
            streaks.append([seed])
    parts = [
        f"{streak[0]}-{streak[-1]}" if len(streak) >= 3 else ", ".join(map(str, streak))
        for streak in streaks
    ]
    repeated = [f"{seed} ({n} times)" for seed, n in sorted(Counter(seeds).items()) if n > 1]
    if repeated:
        parts.append("repeated: " + ", ".join(repeated))
    return f"{len(seeds)} ({', '.join(parts)})"


def iterations_text(setting: SettingResults) -> str:
    """Planned iterations, and which seeds stopped early."""
    planned = sorted({run.planned for run in setting.runs})
    stopped = [
        f"seed {run.seed} stopped at {run.done}/{run.planned}"
        for run in setting.runs
        if run.done < run.planned
    ]
    text = "/".join(str(n) for n in planned)
    return f"{text} ({'; '.join(stopped)})" if stopped else text


def best_text(run: RunResult) -> str:
    """The oracle's best w: the midpoint, and the interval of the weights tied for best (more
    than two skills: the best weight vector)."""
    if run.best_weights is not None:
        return vector_text(run.best_weights)
    if run.best_interval is None:
        return f"{run.best_weight:.2f}"
    low, high = run.best_interval
    return f"{run.best_weight:.2f} [{low:.2f}, {high:.2f}]"


WEIGHTS_NOTE = (
    "w is the first skill's weight. The oracle's best w is the middle of the weights whose "
    "expected return is within one standard error of the best's (the interval beside it; with "
    "more than two skills, the centre of the tied weight vectors, one weight per skill). The "
    "bandit's own estimate is its most-played arm, or the end of its most-visited path for HOO "
    "and Zooming; the mean of the chosen weights is the paper's estimate."
)
"""What the table's weight columns mean, said under it by `lab sweep` and `lab report`."""
HEADER = (
    "| preset | bandit | params | seeds | iterations | final mean reward"
    " | final cumulative regret | regret per iteration, first tenth → last tenth"
    " | final best-w estimate (the bandit's own) | mean chosen w (the paper's estimate)"
    " | oracle best w [tied for best] |"
)


def markdown_table(settings: list[SettingResults]) -> list[str]:
    """The table's lines, then each bandit's best setting."""
    lines = [HEADER, "|---" * HEADER.count(" | ") + "|---|"]
    names = varying(settings)
    for s in settings:
        weights = sorted({best_text(run) for run in s.runs if run.best_weight is not None})
        cells = [
            s.preset,
            s.bandit,
            s.label(names),
            seeds_text([run.seed for run in s.runs]),
            iterations_text(s),
            s.cell("mean_reward"),
            s.cell("regret"),
            f"{s.cell('regret_first')} → {s.cell('regret_last')}",
            s.cell("estimate"),
            s.cell("mean_weight"),
            ", ".join(weights) or "—",
        ]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    lines += ["", "Best setting of each bandit (highest final mean reward):", ""]
    for s in best_settings(settings):
        best = s.cell("mean_reward")
        lines.append(f"- {s.bandit} ({s.preset}): {s.label(names)}, mean reward {best}")
    return lines + paired_lines(settings)


T_975 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
    2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)  # fmt: skip
"""Student's t, its 97.5% quantile for 1 to 30 degrees of freedom (1.96 beyond)."""
PAIRED_NOTE = (
    "A run with a given seed sees the same layouts and contexts whatever its bandit, so "
    "settings are compared seed by seed: the mean difference of their final mean rewards over "
    "the seeds both ran, with its 95% confidence interval (Student's t), and the seeds that a "
    "difference of that size and spread needs before its interval leaves 0."
)


def t_975(df: int) -> float:
    return T_975[df - 1] if df <= len(T_975) else 1.96


@dataclass(frozen=True)
class Paired:
    """a - b in final mean reward, seed by seed."""

    mean: float
    half_width: float
    """of the 95% confidence interval"""
    seeds: int
    sd: float
    """of the per-seed differences (ddof 1)"""

    @property
    def shown(self) -> bool:
        return abs(self.mean) > self.half_width

    def seeds_needed(self, most: int = 10_000) -> int | None:
        """The fewest seeds whose interval, at this mean and spread, leaves 0 (None: more than
        `most`, or no difference at all)."""
        if self.mean == 0:
            return None
        if self.sd == 0:
            return 2
        n = 2
        while n <= most and t_975(n - 1) * self.sd / np.sqrt(n) >= abs(self.mean):
            n += 1
        return n if n <= most else None


def paired(a: SettingResults, b: SettingResults) -> Paired | None:
    """a - b seed by seed (None unless both ran at least two seeds in common)."""
    first = {run.seed: run.mean_reward for run in a.runs}
    second = {run.seed: run.mean_reward for run in b.runs}
    seeds = sorted(first.keys() & second.keys())
    if len(seeds) < 2:
        return None
    d = np.array([first[seed] - second[seed] for seed in seeds])
    sd = float(d.std(ddof=1))
    return Paired(float(d.mean()), t_975(len(d) - 1) * sd / np.sqrt(len(d)), len(d), sd)


FAMILIES = {
    "finite": bandits.FINITE,
    "continuous": bandits.CONTINUOUS,
    "contextual": bandits.CONTEXTUAL,
}
"""The bandits compared among themselves first: the paper's claims are within and across these."""


def verdict(found: Paired) -> str:
    """What a paired difference says, in words."""
    needed = found.seeds_needed()
    if found.mean == 0 and found.sd == 0:
        return "the same on every seed"
    if found.shown:
        return (
            f"{'higher' if found.mean > 0 else 'lower'}, shown with {found.seeds} seeds "
            f"({needed} would do)"
        )
    more = f"about {needed} seeds" if needed else "more than 10,000 seeds"
    return f"no difference shown with {found.seeds} seeds ({more} would show one of this size)"


def paired_lines(settings: list[SettingResults]) -> list[str]:
    """Within each family of bandits (`FAMILIES`), each bandit's best setting against the
    family's best, then each family's best against the best of all, seed by seed; and the
    settings whose runs returned exactly the same on every seed."""
    names = varying(settings)
    lines = ["", "Paired comparisons across seeds. " + PAIRED_NOTE, ""]
    groups: dict[tuple[str, str], list[SettingResults]] = {}
    for s in best_settings(settings):
        groups.setdefault((s.preset, s.key[3]), []).append(s)

    def mean(s: SettingResults) -> float:
        return s.stat("mean_reward")[0]

    def compare(s: SettingResults, top: SettingResults, among: str) -> None:
        if s is not top and (found := paired(s, top)) is not None:
            lines.append(
                f"- {s.bandit} ({s.label(names)}) minus {top.bandit} ({top.label(names)}), "
                f"{among}, {s.preset}: {found.mean:+.4f} [{found.mean - found.half_width:+.4f}, "
                f"{found.mean + found.half_width:+.4f}], {verdict(found)}"
            )

    for bests in groups.values():
        tops = []
        for family, members in FAMILIES.items():
            mine = [s for s in bests if s.bandit in members]
            if mine:
                tops.append(top := max(mine, key=mean))
                for s in mine:
                    compare(s, top, f"the best {family}")
        best = max(tops, key=mean)
        for top in tops:
            compare(top, best, "the best of all")
    same: dict[tuple, list[SettingResults]] = {}
    for s in settings:
        returns = tuple(sorted((run.seed, run.mean_reward) for run in s.runs))
        same.setdefault((s.preset, s.key[3], returns), []).append(s)
    twins = [group for group in same.values() if len(group) > 1]
    if twins:
        lines += ["", "Settings whose runs returned exactly the same on every seed:", ""]
    for group in twins:
        listed = ", ".join(f"{s.bandit} ({s.label(names)})" for s in group)
        lines.append(f"- {listed} ({group[0].preset}, {len(group[0].runs)} seeds)")
    return lines
