"""`BanditView`: the page's Bandit mode tab (viser 1.1), its controls and what a run shows.

The plot draws, over t, each skill's chosen weight (two skills: w_t, the first skill's), the
return R_t, its running mean and mu*, the oracle's best expected return (the mean R a bandit
that knew w* would reach). "Watch its episodes" plays the run's latest episode in Watch, at its
w_t. Beside it, for two skills, a picture over w: HOO's tree (its
cells of w by depth) or the arms' selection counts; for more skills, where there is no line to
draw them on, a table: the most played arms (their weight vectors, plays and mean returns), or
HOO's tree in numbers.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import viser
import viser.uplot

import bandits
from bandits._core import stick_breaking
from lab.gui.pictures import arms_picture, skill_stroke, tree_picture
from lab.gui.texts import run_text
from lab.loop.specs import params_text, tunable, vector_text

if TYPE_CHECKING:
    from lab.gui.session import Session

HOO_LABEL = "HOO tree: cells of w by depth, shaded by their mean R"
TOP_ARMS = 5
"""Arms the table of the most played shows (three or more skills)."""


def default_params(bandit: str) -> str:
    """The `NAME=VALUE, ...` text of the parameters a person tunes, at their defaults."""
    return params_text(tunable(bandit))


def arms_table(info: dict[str, np.ndarray], n_skills: int) -> str:
    """The `TOP_ARMS` most played arms of a finite, contextual or zooming bandit (its `info`):
    weight vector, plays, mean return; HOO's tree in numbers. Markdown."""
    if "depth" in info:  # HOO
        return (
            f"HOO's tree: {len(info['depth'])} cells of the box [0, 1]^{n_skills - 1} (each a "
            f"set of weight vectors), {int(info['depth'].max())} deep; its most played path "
            "ends at the estimate above"
        )
    if "counts" not in info:
        return ""
    if "points" in info:  # zooming's active arms: points of the box, weights by stick-breaking
        points = np.asarray(info["points"]).reshape(len(info["counts"]), n_skills - 1)
        arms, what = np.array([stick_breaking(list(u)) for u in points]), "active arms"
    else:
        arms, what = np.asarray(info["arms"]), "arms"
    counts, means = np.asarray(info["counts"]), np.asarray(info["means"])
    contextual = "bonus" in info or "std" in info  # linucb's, lints' means: theta . x
    mean_label = "R at x (est.)" if contextual else "mean R"
    rows = [f"the most played of {len(arms)} {what}:", "", f"| w | plays | {mean_label} |"]
    rows.append("|:--|:-:|:-:|")
    for k in np.argsort(-counts, kind="stable")[:TOP_ARMS]:
        mean = f"{means[k]:.3f}" if np.isfinite(means[k]) else "-"
        rows.append(f"| {vector_text(arms[k])} | {int(counts[k])} | {mean} |")
    return "\n".join(rows)


class BanditView:
    """Bandit mode's controls (built in the page's open tab) and `show`, which draws a run."""

    def __init__(
        self,
        server: viser.ViserServer,
        names: tuple[str, ...],
        button: Callable[..., Any],
    ) -> None:
        gui, self.names = server.gui, names
        self.algorithm_dropdown = gui.add_dropdown("algorithm", bandits.NAMES, initial_value="hoo")
        self.params_input = gui.add_text("parameters", default_params("hoo"))
        self.algorithm_dropdown.on_update(
            lambda _: setattr(
                self.params_input, "value", default_params(self.algorithm_dropdown.value)
            )
        )
        self.run_seed_input = gui.add_text("seed", "0", hint="a whole number >= 0")
        self.iterations_input = gui.add_text("iterations", "1000", hint="a whole number >= 1")
        start = {
            "bandit": lambda: self.algorithm_dropdown.value,
            "params": lambda: self.params_input.value,
            "seed": lambda: self.run_seed_input.value,
            "iterations": lambda: self.iterations_input.value,
        }
        self.start_button = button(
            "Start", "start_run", lambda: {k: get() for k, get in start.items()}
        )
        button("Pause run", "pause_run", lambda: True)
        button("Resume run", "pause_run", lambda: False)
        button("Stop run", "stop_run")
        button("Watch its episodes", "watch_run")
        self.run_md = gui.add_markdown("No run yet: pick a bandit and press Start.")
        if len(names) == 2:
            weights = (viser.uplot.Series(label="w_t", stroke="purple"),)
            title = "Algorithm 1: w_t, R_t, running mean, mu*"
        else:
            weights = tuple(
                viser.uplot.Series(label=f"w({name})", **skill_stroke(name)) for name in names
            )
            title = "Algorithm 1: each skill's w_t, R_t, running mean, mu*"
        series = (
            viser.uplot.Series(label="t"),
            *weights,
            viser.uplot.Series(label="R_t", stroke="lightgray"),
            viser.uplot.Series(label="mean R", stroke="green", width=2),
            viser.uplot.Series(label="mu*", stroke="red", dash=(6.0, 4.0)),
        )
        self.learning_plot = gui.add_uplot(  # one point to start: uPlot never ranges empty data
            tuple(np.zeros(1) for _ in series),
            series,
            title=title,
            scales={"x": viser.uplot.Scale(time=False)},
            aspect=1.4,
        )
        self.bandit_image = gui.add_image(
            np.full((20, 300, 3), 250, dtype=np.uint8),
            label="",
            format="png",
            visible=len(names) == 2,
        )
        self.arms_md = gui.add_markdown("", visible=len(names) > 2)
        self.shown: tuple[Any, str] | None = None
        """the run's view and state last shown"""
        self.plotted = 0.0

    def show(self, session: Session) -> None:
        """The session's run: its status, the plot, the tree or the arms."""
        run, view = session.run, session.run.view
        self.shown, self.plotted = (view, run.state), time.monotonic()
        if view.t:
            t = np.arange(1, view.t + 1, dtype=np.float64)
            mean = np.cumsum(view.rewards) / t
            shown = view.weights[:, :1] if len(self.names) == 2 else view.weights
            best = np.full(view.t, session.run_best)
            self.learning_plot.data = (t, *shown.T, view.rewards, mean, best)
        self.run_md.content = run_text(session, run)
        info = view.info
        if len(self.names) > 2:
            self.arms_md.content = arms_table(info, len(self.names))
        elif run.spec.bandit == "hoo":
            means = info["mean"][np.isfinite(info["mean"])]
            shading = (
                f" from {means.min():.2f} (blue) to {means.max():.2f} (yellow)"
                if len(means)
                else ""
            )
            self.bandit_image.label = f"{HOO_LABEL}{shading}; grey: unplayed"
            self.bandit_image.image = tree_picture(info)
        elif "counts" in info:
            where = np.asarray(info.get("arms", info.get("points")))
            where = where[:, 0] if where.ndim == 2 else where  # the first skill's weight
            self.bandit_image.label = "selections per arm, at its w"
            self.bandit_image.image = arms_picture(where, np.asarray(info["counts"]))
