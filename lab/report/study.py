"""The map of `lab study` as figures and tables (`lab.loop.study` computes it).

map.png     the oracle's map: a column per (policy, rule), rows w* (the best weight, on a
            log-odds scale: under Eq. 9 it matters through tau log(w / (1 - w))), the gap
            to w = 0.5, the gap to the better edge (w = 0 or 1), and the skills' wrong pickups, each
            over tau (x, log-spaced) and dv (y); the cells where "find the best w" is a real
            question (`Cell.question`) outlined
dqn.png     the shipped DQN skills beside the oracle at the taus the library holds, over dv:
            under Eq. 9 the best weight's shift tau log(w* / (1 - w*)) beside dv (what Eq. 8
            says the shift must be to compose the values (1, 1 - dv) exactly), under max-weighted
            w* and the oracle's tie interval; a panel per (rule, policy, tau)
map.md      the region's size per (skills, policy, rule), then every cell in a table
map.csv     every cell, one row each, for other tools
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from lab.loop.study import MAX_WRONG, MIN_GAP, Cell

FILES = ("map.png", "dqn.png", "map.md", "map.csv")
LOG_ODDS = 7.0
"""The log-odds log(w / (1 - w)) at the ends of map.png's w* scale: w from 0.0009 to 0.9991."""
EDGE_SHIFT = 1.2
"""Where dqn.png draws a shift of +-inf (w* at an edge)."""
W_TICKS = (0.001, 0.01, 0.1, 0.5, 0.9, 0.99, 0.999)
ROWS = (
    ("log_odds", "w*, the best weight of the purple circle", (-LOG_ODDS, LOG_ODDS), "coolwarm"),
    ("gap_half", "mu* - mu(0.5)", (0.0, 0.1), "viridis"),
    ("gap_edge", "mu* - max(mu(0), mu(1)), the better edge", (0.0, 0.1), "viridis"),
    ("wrong", "the skills' wrong pickups", (0.0, 0.2), "magma"),
)
"""Each row of map.png: the cell's number, its title, its colour range and map."""
COLUMNS = (
    "skills",
    "tau",
    "dv",
    "policy",
    "rule",
    "best",
    "w_star",
    "low",
    "high",
    "shift",
    "mu_half",
    "gap_half",
    "gap_edge",
    "wrong",
    "standard_error",
    "question",
)


def grid_of(cells: Sequence[Cell], name: str, taus: list[float], dvs: list[float]) -> np.ndarray:
    """The cells' `name` as a matrix [dv, tau] (NaN where there is no cell)."""
    out = np.full((len(dvs), len(taus)), np.nan)
    for cell in cells:
        out[dvs.index(cell.dv), taus.index(cell.tau)] = float(getattr(cell, name))
    return np.clip(out, -LOG_ODDS, LOG_ODDS) if name == "log_odds" else out


TENSOR_RANGES = {
    "w_star": (0.0, 1.0),
    "shift": (-1.0, 1.0),
    **{name: limits for name, _, limits, _ in ROWS if name != "log_odds"},
    "best": None,
}
"""The numbers map.rrd holds as heat maps, and their colour ranges (None: the viewer's own)."""


def tensors(
    cells: Sequence[Cell],
) -> tuple[dict[str, tuple[np.ndarray, tuple[float, float] | None]], list[str]]:
    """The heat maps of map.rrd, by entity path below /map (`skills/policy/rule/number`: a
    matrix [dv, tau] and its colour range), and lines that name their axes."""
    dvs = sorted({c.dv for c in cells})
    maps: dict[str, tuple[np.ndarray, tuple[float, float] | None]] = {}
    axes = [
        f"Each tensor is [dv, tau]: dv = {', '.join(f'{d:g}' for d in dvs[::-1])} (top to bottom)"
    ]
    for kind in sorted({c.skills for c in cells}, key=lambda k: k != "oracle"):
        taus = sorted({c.tau for c in cells if c.skills == kind})
        axes.append(f"{kind}: tau = {', '.join(f'{t:g}' for t in taus)} (left to right)")
        panels = {(c.policy, c.rule) for c in cells if c.skills == kind}
        for policy, rule in sorted(panels, key=lambda p: (p[0] != "greedy", p)):
            mine = [c for c in cells if (c.skills, c.policy, c.rule) == (kind, policy, rule)]
            for name, limits in TENSOR_RANGES.items():
                maps[f"{kind}/{policy}/{rule}/{name}"] = (grid_of(mine, name, taus, dvs), limits)
    return maps, axes


def outline(ax: Axes, region: np.ndarray) -> None:
    """Draw the border of the True cells of `region` [rows, cols] (image coordinates)."""
    rows, cols = region.shape
    for r in range(rows):
        for c in range(cols):
            if not region[r, c]:
                continue
            for dr, dc, xs, ys in (
                (-1, 0, (c - 0.5, c + 0.5), (r - 0.5, r - 0.5)),
                (1, 0, (c - 0.5, c + 0.5), (r + 0.5, r + 0.5)),
                (0, -1, (c - 0.5, c - 0.5), (r - 0.5, r + 0.5)),
                (0, 1, (c + 0.5, c + 0.5), (r - 0.5, r + 0.5)),
            ):
                inside = 0 <= r + dr < rows and 0 <= c + dc < cols and region[r + dr, c + dc]
                if not inside:
                    ax.plot(xs, ys, color="white", linewidth=2.5, solid_capstyle="round")


def map_figure(cells: Sequence[Cell], path: Path) -> None:
    """map.png: the oracle's cells (see the module docstring)."""
    oracle = [c for c in cells if c.skills == "oracle"]
    taus = sorted({c.tau for c in oracle})
    dvs = sorted({c.dv for c in oracle})
    panels = sorted({(c.policy, c.rule) for c in oracle}, key=lambda p: (p[0] != "greedy", p))
    figure = Figure(figsize=(4.2 * len(panels) + 1.5, 3.4 * len(ROWS) + 1.2), layout="constrained")
    axes = figure.subplots(len(ROWS), len(panels), squeeze=False)
    for column, (policy, rule) in enumerate(panels):
        mine = [c for c in oracle if (c.policy, c.rule) == (policy, rule)]
        region = grid_of(mine, "question", taus, dvs) > 0.5
        for row, (name, title, (low, high), colours) in enumerate(ROWS):
            ax = axes[row, column]
            image = ax.imshow(
                grid_of(mine, name, taus, dvs),
                origin="lower",
                aspect="auto",
                cmap=colours,
                vmin=low,
                vmax=high,
                interpolation="nearest",
            )
            outline(ax, region)

            ax.set_xticks(range(len(taus)), [f"{t:g}" for t in taus], fontsize=7, rotation=45)
            ax.set_yticks(range(len(dvs)), [f"{d:g}" for d in dvs], fontsize=7)
            ax.set_xlabel("tau")
            ax.set_ylabel("dv (v = 1, 1 - dv)")
            ax.set_title(f"{title}\n{policy}, {rule}", fontsize=9)
            if name == "log_odds" and column == len(panels) - 1:
                bar = figure.colorbar(image, ax=axes[row, :], extend="both")
                ticks = [math.log(w / (1 - w)) for w in W_TICKS]
                bar.set_ticks(ticks, labels=[str(w) for w in W_TICKS])
                bar.set_label("w* (a log-odds scale)")
            elif column == len(panels) - 1:
                figure.colorbar(image, ax=axes[row, :], extend="max")
    figure.suptitle(
        "Where the best weight is a real question (outlined: both gaps >= "
        f"{MIN_GAP:g} and wrong pickups <= {MAX_WRONG:.0%}); the oracle's skills, exact",
        fontsize=11,
    )
    FigureCanvasAgg(figure).print_png(str(path))


def dqn_figure(cells: Sequence[Cell], path: Path) -> None:
    """dqn.png: the best weight over dv, the DQN skills beside the oracle at the taus both have:
    under Eq. 9 its shift tau log(w* / (1 - w*)) beside Eq. 8's exact value difference dv,
    under max-weighted w* itself."""
    dqn_taus = sorted({c.tau for c in cells if c.skills == "dqn"})
    policies = sorted({c.policy for c in cells}, key=lambda p: p != "greedy")
    columns = [(policy, tau) for policy in policies for tau in dqn_taus] or [("", 0.0)]
    rules = sorted({c.rule for c in cells}, key=lambda r: r != "eq9")
    figure = Figure(figsize=(4.2 * len(columns), 3.4 * len(rules)), layout="constrained")
    axes = figure.subplots(len(rules), len(columns), squeeze=False)
    for row, rule in enumerate(rules):
        for column, (policy, tau) in enumerate(columns):
            ax = axes[row, column]
            if not dqn_taus:
                ax.text(0.5, 0.5, "no DQN skills in this study", ha="center", va="center")
                ax.set_axis_off()
                continue
            for kind, style in (("oracle", "-"), ("dqn", "--")):
                line = sorted(
                    (
                        c
                        for c in cells
                        if (c.skills, c.tau, c.policy, c.rule) == (kind, tau, policy, rule)
                    ),
                    key=lambda c: c.dv,
                )
                dv = [c.dv for c in line]
                if rule == "eq9":
                    shift = np.clip([c.shift for c in line], -EDGE_SHIFT, EDGE_SHIFT)
                    ax.plot(dv, shift, style, marker=".", label=f"{kind}")
                else:
                    ax.plot(dv, [c.w_star for c in line], style, marker=".", label=f"{kind}")
                    if kind == "oracle":
                        low, high = [c.low for c in line], [c.high for c in line]
                        ax.fill_between(dv, low, high, alpha=0.15, label="oracle's tie")
            if rule == "eq9":
                top = max(c.dv for c in cells)
                ax.plot(
                    [0, top], [0, top], ":", color="grey", label="Eq. 8 as tau -> 0: shift = dv"
                )
                ax.axhline(EDGE_SHIFT, color="black", linewidth=0.6)
                ax.set_ylim(-0.1, EDGE_SHIFT + 0.1)
                ax.set_ylabel(f"shift tau log(w*/(1 - w*)); {EDGE_SHIFT:g}: w* = 1")
            else:
                ax.set_ylim(-0.02, 1.02)
                ax.set_ylabel("w*")
            ax.set_xlabel("dv (v = 1, 1 - dv)")
            ax.set_title(f"{rule}, {policy}, tau {tau:g}", fontsize=9)
            ax.legend(fontsize=7)
    figure.suptitle("The shipped DQN skills' best weight beside the oracle's", fontsize=11)
    FigureCanvasAgg(figure).print_png(str(path))


def region_summary(cells: Sequence[Cell]) -> list[str]:
    """A markdown table: how many cells of each (skills, policy, rule) are in the region."""
    lines = [
        "| skills | policy | rule | cells where w is a real question | taus there |",
        "|---|---|---|---:|---|",
    ]
    keys = sorted(
        {(c.skills, c.policy, c.rule) for c in cells},
        key=lambda k: (k[0] != "oracle", k[1] != "greedy", k[2] != "eq9"),
    )
    for key in keys:
        mine = [c for c in cells if (c.skills, c.policy, c.rule) == key]
        inside = [c for c in mine if c.question]
        taus = ", ".join(f"{t:g}" for t in sorted({c.tau for c in inside})) or "none"
        lines.append(f"| {' | '.join(key)} | {len(inside)} of {len(mine)} | {taus} |")
    return lines


def cell_row(cell: Cell) -> str:
    edges = f"[{cell.low:.6g}, {cell.high:.6g}]"
    return (
        f"| {cell.skills} | {cell.tau:g} | {cell.dv:g} | {cell.policy} | {cell.rule} | "
        f"{cell.best:.4f} ± {cell.standard_error:.4f} | {cell.w_star:.6g} {edges} | "
        f"{cell.shift:.3g} | "
        f"{cell.gap_half:.4f} | {cell.gap_edge:.4f} | {cell.wrong:.2%} | "
        f"{'yes' if cell.question else ''} |"
    )


def write_tables(cells: Sequence[Cell], out: Path, command: str, seconds: float) -> None:
    """map.md and map.csv (see the module docstring)."""
    lines = [
        "# The map of weighted composition",
        "",
        f"Made by `{command}` in {seconds:.0f} s. Two skills, purple circle (weight w) and beige "
        "square (1 - w); v = (1, 1 - dv) for them, the other objects -1, a step 0.1. Exact "
        "expectations over the truth's layouts (no bandit, no sampled episode). w* is the middle "
        "of the weights tied with the best (within one standard error of the paired "
        f"difference). A real question: both gaps >= {MIN_GAP:g} and the skills' wrong pickups "
        f"<= {MAX_WRONG:.0%}.",
        "",
        *region_summary(cells),
        "",
        "| skills | tau | dv | policy | rule | mu* ± SE | w* [tied] | shift | mu* - mu(0.5) | "
        "mu* - better edge | wrong pickups | real question |",
        "|---|---:|---:|---|---|---:|---|---:|---:|---:|---:|---|",
        *(cell_row(cell) for cell in cells),
        "",
    ]
    (out / "map.md").write_text("\n".join(lines))
    with open(out / "map.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(COLUMNS)
        for cell in cells:
            row = cell.to_dict()
            writer.writerow([row[name] for name in COLUMNS])


def write_study(cells: Sequence[Cell], out: Path, command: str, seconds: float) -> None:
    """Every file of `FILES` into `out`."""
    out.mkdir(parents=True, exist_ok=True)
    map_figure(cells, out / "map.png")
    dqn_figure(cells, out / "dqn.png")
    write_tables(cells, out, command, seconds)
