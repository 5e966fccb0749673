"""The default layouts (blueprints) saved with a run's recording: where each view goes.

A run (`lab.record.writer`): the game, its value maps and the configuration on the left; on
the right a grid of the bandit's story (chosen weights, best-weight estimates, return, regret,
the oracle's mu(w) with w*, and HOO's tree, Zooming's arms or the arms' counts). Every time
series, a training's and a comparison's too, is drawn over the whole recording (`series`).
"""

from __future__ import annotations

import rerun as rr
import rerun.blueprint as rrb

WHOLE = rrb.TimeAxis(
    view_range=rr.TimeRange(
        start=rr.TimeRangeBoundary.infinite(), end=rr.TimeRangeBoundary.infinite()
    )
)
"""A time series' x axis over the whole recording (without it, the viewer showed a training's
curves over its last 1,000 env steps only)."""


def series(**view: object) -> rrb.TimeSeriesView:
    """A time series view over the whole recording (WHOLE)."""
    return rrb.TimeSeriesView(axis_x=WHOLE, **view)


def blueprint(skill_names: list[str], contextual: bool, bandit: str) -> rrb.Blueprint:
    """The default layout: the game and its value maps left, the bandit's story right."""
    maps = [value_map_view(name) for name in skill_names]
    learning = [
        series(origin="/bandit/weight", name="chosen weights w_t"),
        series(contents=["/bandit/reward", "/bandit/mean_reward"], name="return R_t and mean"),
        series(origin="/bandit/regret", name="cumulative regret"),
    ]
    if not contextual and len(skill_names) == 2:
        first = skill_names[0]
        estimates = [f"/bandit/estimate/{first}", f"/bandit/mean_weight/{first}"]
        view = series(contents=[*estimates, "/oracle/best_weight/**"], name=f"best w of {first}")
        learning.insert(1, view)
    elif not contextual:
        contents = ["/bandit/mean_weight/**", "/oracle/best_weight/**"]
        view = series(contents=contents, name="mean chosen w and the best w")
        learning.insert(1, view)
    if len(skill_names) == 2:
        name = "mu(w | x_t) and its best w" if contextual else "mu(w), w* and the estimate"
        learning.append(rrb.Spatial2DView(origin="/oracle/curve", name=name))
    if bandit == "hoo":
        learning.append(
            rrb.Spatial2DView(origin="/bandit/hoo", name="HOO tree (w across, depth down)")
        )
    elif bandit == "zooming":
        name = "Zooming's active arms (w, mean)"
        learning.append(rrb.Spatial2DView(origin="/bandit/zooming", name=name))
    else:
        learning.append(rrb.BarChartView(origin="/bandit/arms", name="arm selections"))
    if contextual:
        learning.append(rrb.BarChartView(origin="/bandit/context", name="context x_t"))
    game = rrb.Vertical(
        rrb.Spatial2DView(origin="/env", name="game"),
        rrb.Horizontal(value_map_view("composed"), *maps),
        rrb.TextDocumentView(origin="/config", name="configuration"),
        row_shares=[3, 2, 2],
    )
    return rrb.Blueprint(
        rrb.Horizontal(game, rrb.Grid(*learning, grid_columns=2), column_shares=[2, 3]),
        collapse_panels=True,
    )


def value_map_view(name: str) -> rrb.Spatial2DView:
    """The value map of `name` (a skill, or "composed"), and the walls over it."""
    return rrb.Spatial2DView(origin=f"/q/{name}", name=f"Q {name}")
