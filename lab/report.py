"""`lab report`: the paper's figures and a table from run recordings (.rrd), offline.

    lab report [FILE_OR_DIR ...] [--out DIR]

Each recording is read with rerun's chunk reader (no viewer, no network): its /config and the
bandit's series only, never images. Runs are grouped into settings (preset, bandit, params);
their seeds are the replicates. DIR receives:

    bandits.png       each bandit at its best setting (highest final mean reward), running mean
                      reward, mean ± std across seeds: context-free ones in one panel (the
                      paper's Figure 2), contextual ones in another (Figure 3)
    mean_reward.png   running mean reward of every setting, mean ± std across seeds (a panel
                      per bandit and preset: the paper's Figures 5 to 7)
    arms.png          final arm-selection counts of finite and contextual bandits, mean ± std
                      (the paper's Figure 4)
    estimates.png     HOO's and Zooming's best-weight estimate over iterations, mean ± std, with
                      the oracle's best weight
    regret.png        cumulative regret, mean ± std across seeds (a panel per bandit and preset)
    report.md         a table per setting and the figures

The std is across seeds (numpy's, ddof 0). A killed run's file (no footer) is reported up to its
last recorded iteration and marked "stopped at k/N"; one cut mid-message, which the reader
refuses whole, is read from a copy of what precedes the cut (`rerun rrd optimize
--continue-on-error`). A file that cannot be read, or is not a run's recording, prints one line
to stderr ("skipped PATH: why") and the others are reported.
"""

from __future__ import annotations

import json
import math
import sys
import textwrap
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import bandits
from bandits.arms import weight_grid
from lab.recording import read_chunks

ENTITIES = [
    "/config",
    "/bandit/reward",
    "/bandit/mean_reward",
    "/bandit/regret",
    "/bandit/estimate/**",
    "/bandit/arms",
]
"""What `read_run` reads of a recording."""
CONFIG_KEYS = ("name", "bandit", "params", "seed", "preset", "skills", "iterations")
"""The /config keys a run's recording must have."""
FIGURES = ("bandits.png", "mean_reward.png", "arms.png", "estimates.png", "regret.png")
COMPARISONS = {
    "paper": "context-free bandits at their best settings (Figure 2)",
    "paper-contextual": "contextual bandits at their best settings (Figure 3)",
}
"""The title of each preset's panel of bandits.png."""
STRUCTURAL = (
    "n_skills",
    "arms",
    "ties",
    "max_depth",
    "min_radius",
    "context_dim",
    "l2_lambda",
)
"""Params that figures leave unnamed while they hold the bandit's default (or one it derives)."""
PANEL_COLUMNS = 3
LEGEND_WIDTH = 40  # characters a line of a legend entry


@dataclass(frozen=True)
class Run:
    """One run read back from its recording: the configuration and the per-iteration series."""

    path: Path
    """the .rrd file"""
    config: dict[str, Any]
    """the run's configuration (the JSON of /config)"""
    iteration: np.ndarray
    """the iterations recorded, ascending (int64); every series below is indexed like it"""
    reward: np.ndarray
    """R_t, the episode's return"""
    mean_reward: np.ndarray
    """the running mean of R_1..R_t"""
    regret: np.ndarray
    """cumulative regret against the oracle's best"""
    estimate: np.ndarray
    """the bandit's best-weight estimate of the first skill, w (NaN where not recorded)"""
    arm_counts: np.ndarray | None
    """the last recorded arm-selection counts (finite and contextual bandits), else None"""

    @property
    def done(self) -> int:
        """Iterations recorded."""
        return len(self.iteration)

    @property
    def planned(self) -> int:
        """Iterations the run was configured for."""
        return int(self.config["iterations"])


@dataclass(frozen=True)
class Setting:
    """The runs of one algorithm setting: a preset, a bandit and its params; seeds replicate."""

    preset: str
    bandit: str
    params: dict[str, Any]
    runs: tuple[Run, ...]

    @property
    def shown_params(self) -> dict[str, Any]:
        """The params figures name: all but structural ones left at (or derived by) default."""
        defaults = bandits.defaults(self.bandit)
        return {
            key: value
            for key, value in self.params.items()
            if key not in STRUCTURAL or defaults.get(key) not in (None, value)
        }

    @property
    def label(self) -> str:
        """The bandit and its params, as figures name the setting."""
        return f"{self.bandit} {params_text(self.shown_params)}"

    def regret_rates(self) -> tuple[np.ndarray, np.ndarray]:
        """Each run's regret per iteration over its first and its last tenth of iterations."""
        first, last = [], []
        for run in self.runs:
            k = max(1, run.done // 10)
            first.append(run.regret[k - 1] / k)
            before = run.regret[-1 - k] if run.done > k else 0.0
            last.append((run.regret[-1] - before) / k)
        return np.array(first), np.array(last)

    def final(self, series: str) -> np.ndarray:
        """Each run's last recorded value of a series."""
        return np.array([getattr(run, series)[-1] for run in self.runs])

    def stacked(self, series: str) -> tuple[np.ndarray, np.ndarray]:
        """The iterations any run recorded, and a [runs, iterations] matrix (NaN: not recorded)."""
        iterations = np.unique(np.concatenate([run.iteration for run in self.runs]))
        matrix = np.full((len(self.runs), len(iterations)), np.nan)
        for row, run in zip(matrix, self.runs, strict=True):
            row[np.searchsorted(iterations, run.iteration)] = getattr(run, series)
        return iterations, matrix


@dataclass(frozen=True)
class ReportCommand:
    """Settings of `lab report`."""

    paths: tuple[str, ...] = field(default=("recordings",), metadata={"positional": True})
    """recordings to report: .rrd files, or directories (every *.rrd below them)"""
    out: str = "report"
    """directory the figures and report.md are written to"""


def report(command: ReportCommand) -> None:
    """Figures and a table from run recordings (.rrd), offline."""
    files = find_recordings(command.paths)
    runs, skipped = [], []
    for path in files:
        try:
            runs.append(read_run(path))
        except ValueError as error:
            print(f"skipped {error}", file=sys.stderr)
            skipped.append(str(error))
    if not runs:
        raise ValueError(
            f"none of the {len(files)} recordings in {', '.join(command.paths)} could be read"
        )
    settings = group(runs)
    out = Path(command.out)
    out.mkdir(parents=True, exist_ok=True)
    figures = write_figures(settings, out)
    (out / "report.md").write_text(markdown(settings, figures, skipped))
    print(f"report of {len(runs)} runs in {len(settings)} settings: {out / 'report.md'}")


def find_recordings(paths: tuple[str, ...]) -> list[Path]:
    """The files named, and every *.rrd below the directories named, in order."""
    files: list[Path] = []
    for name in paths:
        path = Path(name)
        if path.is_dir():
            files += sorted(p for p in path.rglob("*.rrd") if p.is_file())
        elif path.is_file():
            files.append(path)
        else:
            raise FileNotFoundError(f"no such recording file or directory: {name}")
    if not files:
        raise ValueError(f"no .rrd files in {', '.join(paths)}")
    return files


def read_run(path: str | Path) -> Run:
    """Read one run's recording: its /config and bandit series (ValueError if it cannot)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such recording file: {path}")
    try:
        chunks = read_chunks(path, ENTITIES)
    except (RuntimeError, ValueError) as error:
        raise ValueError(f"{path}: {unreadable_reason(path, error)}") from None
    batches: dict[str, list[pa.RecordBatch]] = defaultdict(list)
    for chunk in chunks:
        batch = chunk.to_record_batch()
        if chunk.entity_path == "/config" or "iteration" in batch.schema.names:
            batches[chunk.entity_path].append(batch)
    config = read_config(path, batches["/config"])
    required = [scalars(batches[f"/bandit/{name}"]) for name in ("reward", "mean_reward", "regret")]
    iteration = required[0][0]
    for iterations, _ in required[1:]:
        iteration = np.intersect1d(iteration, iterations)
    if len(iteration) == 0:
        raise ValueError(f"{path}: no iterations recorded (stopped at 0/{config['iterations']})")
    reward, mean_reward, regret = (on(iteration, *series) for series in required)
    estimate = on(iteration, *scalars(batches[f"/bandit/estimate/{config['skills'][0]}"]))
    return Run(path, config, iteration, reward, mean_reward, regret, estimate, arms(batches))


def unreadable_reason(path: Path, error: Exception) -> str:
    """Why the rerun reader refused a file, in a few words."""
    reason = str(error).removeprefix(f"Failed to read RRD file at {path}: ")
    if "exceeds file size" in reason:
        return (
            f"truncated mid-message ({reason}); `rerun rrd optimize --continue-on-error {path}"
            " -o FIXED.rrd` recovers what precedes the cut"
        )
    return reason


def read_config(path: Path, batches: list[pa.RecordBatch]) -> dict[str, Any]:
    """The run's configuration from its /config TextDocument."""
    if not batches or "TextDocument:text" not in batches[-1].schema.names:
        raise ValueError(f"{path}: no /config (not a lab run's recording)")
    text = batches[-1].column("TextDocument:text")[-1].as_py()[0]
    try:
        config = json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: /config is not JSON ({error})") from None
    missing = [key for key in CONFIG_KEYS if key not in config]
    if missing:
        raise ValueError(f"{path}: /config lacks {', '.join(missing)} (not a lab run's recording)")
    return config


def scalars(batches: list[pa.RecordBatch]) -> tuple[np.ndarray, np.ndarray]:
    """A Scalars series' iterations (ascending, the last value logged at each) and values."""
    if not batches:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    iterations = np.concatenate([b.column("iteration").to_numpy() for b in batches])
    values = np.concatenate([b.column("Scalars:scalars").flatten().to_numpy() for b in batches])
    order = np.argsort(iterations, kind="stable")
    iterations, values = iterations[order], values[order]
    last = np.append(iterations[1:] != iterations[:-1], True)
    return iterations[last], values[last]


def on(grid: np.ndarray, iterations: np.ndarray, values: np.ndarray) -> np.ndarray:
    """A series' values at the iterations of `grid` (NaN where it has none)."""
    out = np.full(len(grid), np.nan)
    _, at, where = np.intersect1d(grid, iterations, assume_unique=True, return_indices=True)
    out[at] = values[where]
    return out


def arms(batches: dict[str, list[pa.RecordBatch]]) -> np.ndarray | None:
    """The arm-selection counts of the last iteration that logged them."""
    if not batches["/bandit/arms"]:
        return None
    last = max(batches["/bandit/arms"], key=lambda b: b.column("iteration").to_numpy().max())
    row = int(np.argmax(last.column("iteration").to_numpy()))
    return np.asarray(last.column("BarChart:values")[row].as_py()[0]["buffer"], dtype=float)


def group(runs: list[Run]) -> list[Setting]:
    """Runs grouped by (preset, bandit, params), in the paper's bandit order."""
    groups: dict[tuple[str, str, str], list[Run]] = defaultdict(list)
    for run in runs:
        c = run.config
        groups[c["preset"], c["bandit"], json.dumps(c["params"], sort_keys=True)].append(run)
    order = {name: i for i, name in enumerate(bandits.NAMES)}
    keys = sorted(groups, key=lambda k: (k[0], order.get(k[1], len(order)), k[1], k[2]))
    return [
        Setting(preset, bandit, json.loads(params), tuple(groups[preset, bandit, params]))
        for preset, bandit, params in keys
    ]


def params_text(params: dict[str, Any], width: int = 24) -> str:
    """`key=value, ...` of the params set (None ones left out), each value cut to `width`."""
    parts = []
    for key, value in sorted(params.items()):
        if value is None:
            continue
        if isinstance(value, float):
            text = f"{value:g}"
        elif isinstance(value, str):
            text = value
        else:
            text = json.dumps(value, separators=(",", ":"))
        parts.append(f"{key}={text if len(text) <= width else text[: width - 1] + '…'}")
    return ", ".join(parts) or "—"


def mean_std(values: np.ndarray) -> str:
    """`mean ± std` of the finite values, or — if none."""
    values = values[np.isfinite(values)]
    return f"{values.mean():.3f} ± {values.std():.3f}" if len(values) else "—"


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


def seed_count(setting: Setting) -> str:
    n = len(setting.runs)
    return f"{n} seed" if n == 1 else f"{n} seeds"


def iterations_text(setting: Setting) -> str:
    """Planned iterations, and which seeds stopped early."""
    planned = sorted({run.planned for run in setting.runs})
    stopped = [
        f"seed {run.config['seed']} stopped at {run.done}/{run.planned}"
        for run in setting.runs
        if run.done < run.planned
    ]
    text = "/".join(str(n) for n in planned)
    return f"{text} ({'; '.join(stopped)})" if stopped else text


def oracle(setting: Setting, key: str) -> list[float]:
    """The distinct values the runs' oracle gives for `key` (none for contextual presets)."""
    values = {run.config.get("oracle", {}).get(key) for run in setting.runs}
    return sorted(float(v) for v in values if v is not None)


def markdown(settings: list[Setting], figures: dict[str, str], skipped: list[str]) -> str:
    """report.md: the table of settings, the figures, and the files skipped."""
    runs = sum(len(s.runs) for s in settings)
    lines = [
        "# Bandit runs",
        "",
        f"{runs} runs in {len(settings)} settings. Values are mean ± std across seeds (ddof 0)"
        " of each run's last recorded iteration; w is the first skill's weight.",
        "",
        "| preset | bandit | params | seeds | iterations | final mean reward"
        " | final cumulative regret | regret per iteration, first tenth → last tenth"
        " | final best-w estimate | oracle best w |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in settings:
        best = ", ".join(f"{w:.3f}" for w in oracle(s, "best_weight")) or "—"
        cells = [
            s.preset,
            s.bandit,
            params_text(s.shown_params),
            seeds_text([int(run.config["seed"]) for run in s.runs]),
            iterations_text(s),
            mean_std(s.final("mean_reward")),
            mean_std(s.final("regret")),
            " → ".join(mean_std(rate) for rate in s.regret_rates()),
            mean_std(s.final("estimate")),
            best,
        ]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    for name, title in figures.items():
        lines += ["", f"## {title}", "", f"![{title}]({name})"]
    if skipped:
        lines += ["", "## Files not read", ""] + [f"- {reason}" for reason in skipped]
    return "\n".join(lines) + "\n"


def write_figures(settings: list[Setting], out: Path) -> dict[str, str]:
    """Write the figures that have data into `out`; their file names and titles."""
    panes: dict[str, list[Setting]] = defaultdict(list)  # a panel per bandit and preset
    for s in settings:
        panes[f"{s.bandit} ({s.preset})"].append(s)
    continuous = {k: v for k, v in panes.items() if v[0].bandit in bandits.CONTINUOUS}
    finite = [s for s in settings if s.runs[0].arm_counts is not None]
    written = {}

    def save(name: str, title: str, figure: Figure) -> None:
        FigureCanvasAgg(figure)
        figure.savefig(out / name, dpi=100)
        written[name] = title

    for name in FIGURES:
        (out / name).unlink(missing_ok=True)  # no stale figure from an earlier report
    best = best_settings(settings)
    compared = curves(best, "mean_reward", "running mean reward", "best_mean_reward", named=True)
    save("bandits.png", "The bandits compared, each at its best setting", compared)
    reward = curves(panes, "mean_reward", "running mean reward", "best_mean_reward")
    save("mean_reward.png", "Running mean reward of every setting", reward)
    if finite:
        save("arms.png", "Arm selections (final counts)", arm_bars(finite))
    if continuous:
        estimates = curves(continuous, "estimate", "best-w estimate", "best_weight")
        save("estimates.png", "Best-weight estimates of HOO and Zooming", estimates)
    save("regret.png", "Cumulative regret", curves(panes, "regret", "cumulative regret", None))
    return written


def best_settings(settings: list[Setting]) -> dict[str, list[Setting]]:
    """Each bandit's setting of highest final mean reward (mean across seeds), by preset."""
    best: dict[tuple[str, str], Setting] = {}
    for s in settings:
        held = best.get((s.preset, s.bandit))
        if held is None or s.final("mean_reward").mean() > held.final("mean_reward").mean():
            best[s.preset, s.bandit] = s
    panes: dict[str, list[Setting]] = defaultdict(list)
    for (preset, _), s in best.items():
        panes[COMPARISONS.get(preset, f"{preset}: each bandit at its best setting")].append(s)
    return panes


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
    panes: dict[str, list[Setting]],
    series: str,
    ylabel: str,
    oracle_key: str | None,
    named: bool = False,
) -> Figure:
    """A panel per title: each setting's series, mean ± std across seeds, and the oracle's line.

    Legends give each setting's params, led by its bandit's name when `named`.
    """
    figure, axes = panels(len(panes))
    for ax, (title, settings) in zip(axes, panes.items(), strict=True):
        for s in settings:
            iterations, matrix = s.stacked(series)
            mean, std = np.nanmean(matrix, axis=0), np.nanstd(matrix, axis=0)
            text = f"{s.label if named else params_text(s.shown_params)} ({seed_count(s)})"
            label = textwrap.fill(text, LEGEND_WIDTH)
            (line,) = ax.plot(iterations, mean, label=label)
            ax.fill_between(iterations, mean - std, mean + std, color=line.get_color(), alpha=0.2)
        lines = {v for s in settings for v in oracle(s, oracle_key)} if oracle_key else set()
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


def arm_bars(settings: list[Setting]) -> Figure:
    """A panel per setting: the final count of each arm, mean ± std across seeds."""
    figure, axes = panels(len(settings))
    for ax, s in zip(axes, settings, strict=True):
        counts = [run.arm_counts for run in s.runs]
        if len({len(c) for c in counts}) > 1:
            raise ValueError(f"{s.label}: its runs have different numbers of arms")
        matrix = np.stack(counts)
        positions = np.arange(matrix.shape[1])
        ax.bar(positions, matrix.mean(axis=0), yerr=matrix.std(axis=0), capsize=2)
        labels, xlabel = arm_labels(s)
        ax.set_xticks(positions, labels, rotation=90 if len(positions) > 12 else 0)
        shown = f"{params_text(s.shown_params)} ({seed_count(s)})"
        setting = textwrap.fill(shown, LEGEND_WIDTH + 10)
        ax.set_title(f"{s.bandit} ({s.preset})\n{setting}", fontsize="medium")
        ax.set(xlabel=xlabel, ylabel="selections")
    return figure


def arm_labels(setting: Setting) -> tuple[list[str], str]:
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
