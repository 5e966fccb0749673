"""The paper's figures, drawn from run recordings read back (`lab.record.reader.RecordedRun`).

bandits.png       each bandit at its best setting (highest final mean reward), running mean
                  reward, mean ± std across seeds: context-free ones in one panel (the
                  paper's Figure 2), contextual ones in another (Figure 3)
mean_reward.png   running mean reward of every setting, mean ± std across seeds (a panel
                  per bandit and preset: the paper's Figures 5 to 7)
arms.png          final arm-selection counts of finite and contextual bandits, mean ± std
                  (the paper's Figure 4)
estimates.png     HOO's and Zooming's two estimates of the best weight over iterations, mean ±
                  std, side by side: the end of the most-visited path and the mean of the
                  weights chosen so far (the paper's estimator), with the oracle's best
                  weights (the interval tied for best, shaded, and its midpoint)
regret.png        cumulative regret, mean ± std across seeds (a panel per bandit and preset)
"""

from __future__ import annotations

import math
import textwrap
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import bandits
from bandits.arms import weight_grid
from lab.record.reader import RecordedRun
from lab.report.table import Setting, SettingKey, varying

FIGURES = ("bandits.png", "mean_reward.png", "arms.png", "estimates.png", "regret.png")
COMPARISONS = {
    "paper": "context-free bandits at their best settings (Figure 2)",
    "paper-contextual": "contextual bandits at their best settings (Figure 3)",
}
"""The title of each preset's panel of bandits.png."""
PANEL_COLUMNS = 3
LEGEND_WIDTH = 40  # characters a line of a legend entry


@dataclass(frozen=True)
class SettingRecordings(Setting[RecordedRun]):
    """The recordings of one setting's runs: the figures' curves."""

    def legend(self, named: bool, names: tuple[str, ...] = ()) -> str:
        """The params and the replicate settings `names` (led by the bandit's name when
        `named`), and the number of seeds."""
        n = len(self.runs)
        text = f"{self.bandit} {self.label(names)}" if named else self.label(names)
        return f"{text} ({n} seed{'' if n == 1 else 's'})"

    def stacked(self, series: str) -> tuple[np.ndarray, np.ndarray]:
        """The iterations any run recorded, and a [runs, iterations] matrix (NaN: not recorded)."""
        iterations = np.unique(np.concatenate([run.iteration for run in self.runs]))
        matrix = np.full((len(self.runs), len(iterations)), np.nan)
        for row, run in zip(matrix, self.runs, strict=True):
            row[np.searchsorted(iterations, run.iteration)] = getattr(run, series)
        return iterations, matrix

    def oracle(self, key: str) -> list[float]:
        """The distinct values the runs' oracle gives for `key` (none for contextual presets)."""
        values = {run.config.get("oracle", {}).get(key) for run in self.runs}
        return sorted(float(v) for v in values if v is not None)


def write_figures(
    settings: list[SettingRecordings], best: list[SettingKey], out: Path
) -> dict[str, str]:
    """Write the figures that have data into `out`; their file names and titles. `best` names
    each bandit's best setting (`lab.report.table.best_settings`)."""
    panes: dict[str, list[SettingRecordings]] = defaultdict(list)  # a panel per bandit, preset
    for s in settings:
        panes[f"{s.bandit} ({s.preset})"].append(s)
    continuous = {k: v for k, v in panes.items() if v[0].bandit in bandits.CONTINUOUS}
    finite = [s for s in settings if s.runs[0].arm_counts is not None]
    compared: dict[str, list[SettingRecordings]] = defaultdict(list)
    for s in settings:
        if s.key in best:
            title = COMPARISONS.get(s.preset, f"{s.preset}: each bandit at its best setting")
            compared[title].append(s)
    written = {}

    def save(name: str, title: str, figure: Figure) -> None:
        FigureCanvasAgg(figure)
        figure.savefig(out / name, dpi=100)
        written[name] = title

    for name in FIGURES:
        (out / name).unlink(missing_ok=True)  # no stale figure from an earlier report
    names = varying(settings)
    reward = ("mean_reward", "running mean reward", "best_mean_reward")
    figure = curves(compared, *reward, named=True, names=names)
    save("bandits.png", "The bandits compared, each at its best setting", figure)
    save(
        "mean_reward.png",
        "Running mean reward of every setting",
        curves(panes, *reward, names=names),
    )
    if finite:
        save("arms.png", "Arm selections (final counts)", arm_bars(finite, names))
    if continuous:
        estimates = weight_estimates(continuous, names)
        save("estimates.png", "Best-weight estimates of HOO and Zooming", estimates)
    regret = curves(panes, "regret", "cumulative regret", None, names=names)
    save("regret.png", "Cumulative regret", regret)
    return written


def panels(n: int) -> tuple[Figure, list[Axes]]:
    """A figure of n panels, PANEL_COLUMNS a row."""
    columns = min(n, PANEL_COLUMNS)
    rows = math.ceil(n / columns)
    figure = Figure(figsize=(6 * columns, 4 * rows), layout="constrained")
    axes = figure.subplots(rows, columns, squeeze=False).ravel()
    for unused in axes[n:]:
        unused.set_visible(False)
    return figure, list(axes[:n])


def curves(
    panes: dict[str, list[SettingRecordings]],
    series: str,
    ylabel: str,
    oracle_key: str | None,
    named: bool = False,
    names: tuple[str, ...] = (),
) -> Figure:
    """A panel per title: each setting's series, mean ± std across seeds, and the oracle's line.

    Legends give each setting's params, led by its bandit's name when `named`.
    """
    figure, axes = panels(len(panes))
    for ax, (title, settings) in zip(axes, panes.items(), strict=True):
        for s in settings:
            spread(ax, s, series, textwrap.fill(s.legend(named, names), LEGEND_WIDTH))
        lines = {v for s in settings for v in s.oracle(oracle_key)} if oracle_key else set()
        for value in sorted(lines):
            ax.axhline(
                value,
                color="black",
                linestyle="--",
                linewidth=1,
                label=f"oracle's best {value:.3f}",
            )
        ax.set(title=title, xlabel="iteration", ylabel=ylabel)
        ax.legend(fontsize="small")
    return figure


def spread(ax: Axes, s: SettingRecordings, series: str, label: str, **style: object) -> str:
    """Plot a setting's series, mean ± std across seeds; the colour it was drawn in."""
    iterations, matrix = s.stacked(series)
    mean, std = np.nanmean(matrix, axis=0), np.nanstd(matrix, axis=0)
    (line,) = ax.plot(iterations, mean, label=label, **style)
    ax.fill_between(iterations, mean - std, mean + std, color=line.get_color(), alpha=0.2)
    return line.get_color()


def weight_estimates(panes: dict[str, list[SettingRecordings]], names: tuple[str, ...]) -> Figure:
    """A row per continuous bandit: its estimates of the best w, the end of the most-visited
    path (left) and the mean of the chosen weights (right, the paper's), each setting mean ± std
    across seeds, against the oracle's interval of weights tied for best and its midpoint."""
    estimators = {"estimate": "most-visited path's end", "mean_weight": "mean of the chosen w"}
    figure = Figure(figsize=(13, 4 * len(panes)), layout="constrained")
    axes = figure.subplots(len(panes), len(estimators), squeeze=False)
    for row, (title, settings) in zip(axes, panes.items(), strict=True):
        intervals = {
            tuple(run.config["oracle"]["best_interval"])
            for s in settings
            for run in s.runs
            if run.config.get("oracle", {}).get("best_interval")
        }
        for ax, (series, estimator) in zip(row, estimators.items(), strict=True):
            for s in settings:
                if not all(np.isnan(getattr(run, series)).all() for run in s.runs):
                    spread(ax, s, series, textwrap.fill(s.legend(False, names), LEGEND_WIDTH))
            for low, high in sorted(intervals):
                ax.axhspan(low, high, color="black", alpha=0.08)
                label = f"oracle's best w {(low + high) / 2:.2f} [{low:.2f}, {high:.2f}]"
                ax.axhline((low + high) / 2, color="black", linestyle=":", linewidth=1, label=label)
            ax.set(title=f"{title}: {estimator}", xlabel="iteration", ylim=(-0.02, 1.02))
            ax.set_ylabel("w")
        row[-1].legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.02, 1.0))
    return figure


def arm_bars(settings: list[SettingRecordings], names: tuple[str, ...] = ()) -> Figure:
    """A panel per setting: the final count of each arm, mean ± std across seeds."""
    figure, axes = panels(len(settings))
    for ax, s in zip(axes, settings, strict=True):
        counts = [run.arm_counts for run in s.runs]
        if len({len(c) for c in counts}) > 1:
            raise ValueError(
                f"{s.bandit} {s.legend(False)}: its runs have different numbers of arms"
            )
        matrix = np.stack(counts)
        positions = np.arange(matrix.shape[1])
        ax.bar(positions, matrix.mean(axis=0), yerr=matrix.std(axis=0), capsize=2)
        labels, xlabel = arm_labels(s)
        every = max(1, len(positions) // 24)  # at most about 24 labels: the simplex has many arms
        shown = positions[::every]
        ax.set_xticks(shown, [labels[i] for i in shown], rotation=90 if len(positions) > 12 else 0)
        setting = textwrap.fill(s.legend(False, names), LEGEND_WIDTH + 10)
        ax.set_title(f"{s.bandit} ({s.preset})\n{setting}", fontsize="medium")
        ax.set(xlabel=xlabel, ylabel="selections")
    return figure


def arm_labels(setting: SettingRecordings) -> tuple[list[str], str]:
    """Tick labels for the arms (their weights, when the config tells them) and the axis label."""
    config = setting.runs[0].config
    n_arms = len(setting.runs[0].arm_counts)
    grid = np.asarray(config["params"].get("arms") or weight_grid(len(config["skills"])))
    if len(grid) != n_arms:
        return [str(i) for i in range(n_arms)], "arm"
    skills = config["skills"]
    if grid.shape[1] == 2:
        return [f"{w:g}" for w in grid[:, 0]], f"arm: w, the weight of {skills[0]}"
    labels = ["/".join(f"{x:g}" for x in arm) for arm in grid]
    return labels, "arm: weights of " + "/".join(skills)
