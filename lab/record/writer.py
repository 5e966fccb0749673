"""A run's Rerun recording (.rrd): the entity paths of the design, written by `RunRecording`.

Timelines: `iteration` (Algorithm 1's t) and `step` (env steps of the run, counted across its
episodes). Entities:

    /config                   static TextDocument: the run's whole configuration as JSON
                              (bandit, parameters, seed, preset, skills, versions, the oracle's
                              best weight and curve)
    /oracle/mean_reward       static LineStrips2D: points (w, mu(w)), the true expected return
                              (context-free presets; contextual runs log it for x_t, with x_t)
    /bandit/weight/<skill>    Scalars: the weight w_t of each skill
    /bandit/reward            Scalars: R_t, the episode's return under the preference
    /bandit/mean_reward       Scalars: the running mean of R_1..R_t
    /bandit/regret            Scalars: cumulative regret, sum_s mu*(x_s) - mu(w_s, x_s)
    /bandit/estimate/<skill>  Scalars: the bandit's current best-weight estimate (HOO and
                              Zooming: the end of the most-played path)
    /bandit/mean_weight/<skill> Scalars: the mean of the weights chosen so far (the paper's
                              estimate of the best weight)
    /oracle/best_weight/{low,midpoint,high}  Scalars: the weights of the first skill tied for
                              best (within a standard error), logged with each iteration so that
                              they draw as lines beside the estimates (context-free presets);
                              with more than two skills /oracle/best_weight/<skill> instead, the
                              centre of the tied weight vectors
    /bandit/arms              BarChart: arm-selection counts (finite and contextual bandits), at
                              abscissa w, each arm's first weight (more than two skills: at the
                              arm's index in the simplex grid; a sweep: at each checkpoint)
    /bandit/context           BarChart: the context x_t (contextual presets), on iterations that
                              record frames
    /bandit/hoo/tree          Boxes2D: HOO's nodes, interval [lo, hi) of w by depth, coloured by
                              mean; AnyValues count, mean, u_value, b_value per node; the whole
                              tree after the expansion of each iteration that records frames
    /bandit/zooming/arms      Points2D: Zooming's active arms (w, mean) with radii; AnyValues
                              count; on iterations that record frames
    /env/frame                Image: the 84x84 RGB frame (episodes that carry frames)
    /env/action               TextLog: the action taken
    /q/<skill>, /q/composed   Image: the layout's value map, max_a Q of every cell (walls black)

A recording is flushed after every iteration, so a killed run leaves a file readable up to
its last finished iteration; `lab.record.reader.read_chunks` reads such a file back, even one
cut mid-message. A run resumed from a checkpoint taken before iteration t rewrites its file
with what it held before t and goes on from there (`RunRecording(..., keep_before=t)`); the
rewrite goes to a file beside it that then replaces it, so a kill never loses what it held.
"""

from __future__ import annotations

import json
import os
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from lab.env.game import ACTION_NAMES
from lab.record.palette import shade, skill_colours, value_map_image
from lab.record.reader import recording_id, rows_before

APP_ID = "composition-lab"
GREY = (150, 150, 150)


def new_recording_id(name: str) -> str:
    """A recording id of its own for a run named `name`: the name, then a random suffix."""
    return f"{name}-{uuid.uuid4().hex[:8]}"


def blueprint(skill_names: list[str], contextual: bool, bandit: str) -> rrb.Blueprint:
    """The default layout: the game and its value maps left, the bandit's story right."""
    maps = [rrb.Spatial2DView(origin=f"/q/{name}", name=f"Q {name}") for name in skill_names]
    learning = [
        rrb.TimeSeriesView(origin="/bandit/weight", name="chosen weights w_t"),
        rrb.TimeSeriesView(
            contents=["/bandit/reward", "/bandit/mean_reward"], name="return R_t and mean"
        ),
        rrb.TimeSeriesView(origin="/bandit/regret", name="cumulative regret"),
    ]
    if not contextual and len(skill_names) == 2:
        first = skill_names[0]
        estimates = [f"/bandit/estimate/{first}", f"/bandit/mean_weight/{first}"]
        view = rrb.TimeSeriesView(
            contents=[*estimates, "/oracle/best_weight/**"], name=f"best w of {first}"
        )
        learning.insert(1, view)
    elif not contextual:
        contents = ["/bandit/mean_weight/**", "/oracle/best_weight/**"]
        view = rrb.TimeSeriesView(contents=contents, name="mean chosen w and the best w")
        learning.insert(1, view)
    if bandit == "hoo":
        learning.append(rrb.Spatial2DView(origin="/bandit/hoo", name="HOO tree"))
    elif bandit == "zooming":
        learning.append(rrb.Spatial2DView(origin="/bandit/zooming", name="Zooming arms"))
    else:
        learning.append(rrb.BarChartView(origin="/bandit/arms", name="arm selections"))
    if contextual:
        learning.append(rrb.BarChartView(origin="/bandit/context", name="context x_t"))
    game = rrb.Vertical(
        rrb.Spatial2DView(origin="/env", name="game"),
        rrb.Horizontal(rrb.Spatial2DView(origin="/q/composed", name="Q composed"), *maps),
        rrb.TextDocumentView(origin="/config", name="configuration"),
        row_shares=[3, 2, 2],
    )
    return rrb.Blueprint(
        rrb.Horizontal(game, rrb.Vertical(*learning), column_shares=[2, 3]),
        collapse_panels=True,
    )


class RunRecording:
    """Writes one run to one .rrd file; every method logs at the current iteration.

    With `keep_before=t`, an existing file at `path` is rewritten with what it recorded before
    iteration t (a resumed run), instead of being started afresh. `batched` holds what is logged
    in memory until `flush()` (a sweep flushes at its checkpoints), and sends each scalar series
    as one column then: fewer, larger chunks make a file several times smaller than chunks
    flushed every iteration, and a log call costs a fraction.
    """

    def __init__(
        self,
        path: str | Path,
        config: dict[str, Any],
        keep_before: int | None = None,
        batched: bool = False,
    ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        resumed = keep_before is not None and self.path.exists()
        kept = rows_before(self.path, keep_before) if resumed else []
        self.skills: list[str] = list(config["skills"])
        batcher = (
            rr.ChunkBatcherConfig(flush_tick=3600.0, flush_num_bytes=64 << 20) if batched else None
        )
        # Its own id, so that runs of one name stay apart in one viewer; a resumed run keeps its.
        run_id = (recording_id(self.path) if resumed else None) or new_recording_id(config["name"])
        self.stream = rr.RecordingStream(APP_ID, recording_id=run_id, batcher_config=batcher)
        contextual = bool(config.get("contextual"))
        # A resumed file is rewritten beside itself, then renamed over the old one: a kill
        # meanwhile leaves the old file whole (the stream goes on writing to the renamed file).
        target = self.path.with_name(self.path.name + ".partial") if resumed else self.path
        self.stream.save(
            target, default_blueprint=blueprint(self.skills, contextual, config["bandit"])
        )
        self.stream.log("/config", rr.TextDocument(json.dumps(config, indent=2)), static=True)
        oracle = config.get("oracle", {})
        if "w" in oracle:
            self.oracle_curve(np.asarray(oracle["w"]), np.asarray(oracle["mu"]), static=True)
        styles = {
            "/bandit/reward": "R_t",
            "/bandit/mean_reward": "mean R",
            "/bandit/regret": "regret",
        }
        for entity, name in styles.items():
            self.stream.log(entity, rr.SeriesLines(names=name), static=True)
        for name in self.skills:  # each skill's series in its object's colour
            for entity, label, tint in (
                ("weight", f"w_t, {name}", 0.0),
                ("estimate", f"bandit's estimate, {name}", 0.0),
                ("mean_weight", f"mean chosen w, {name}", 0.5),
            ):
                colour = skill_colours(self.skills, tint)[name]
                line = rr.SeriesLines(names=label, colors=colour)
                self.stream.log(f"/bandit/{entity}/{name}", line, static=True)
        low_high = None if contextual else oracle.get("best_interval")
        self.best_weights = {}
        if low_high and len(self.skills) > 2:
            self.best_weights = dict(zip(self.skills, oracle["best_weights"], strict=True))
            for name, w in self.best_weights.items():
                colour = skill_colours(self.skills, 0.3)[name]
                line = rr.SeriesLines(names=f"oracle's best w, {name} {w:.2f}", colors=colour)
                self.stream.log(f"/oracle/best_weight/{name}", line, static=True)
        elif low_high:
            low, high = low_high
            self.best_weights = {"low": low, "midpoint": oracle["best_weight"], "high": high}
            for name, w in self.best_weights.items():
                line = rr.SeriesLines(names=f"oracle's best w, {name} {w:.2f}", colors=GREY)
                self.stream.log(f"/oracle/best_weight/{name}", line, static=True)
        if kept:
            rr.send_chunks(kept, recording=self.stream)
        if resumed:
            self.stream.flush()
            os.replace(target, self.path)
        self.step = 0
        self.batched = batched
        self._iteration = 0
        self._series: dict[str, tuple[list[int], list[float]]] = {}

    def at(self, iteration: int) -> None:
        self._iteration = iteration
        self.stream.set_time("iteration", sequence=iteration)

    def _scalar(self, entity: str, value: float) -> None:
        if not self.batched:
            self.stream.log(entity, rr.Scalars(value))
            return
        iterations, values = self._series.setdefault(entity, ([], []))
        iterations.append(self._iteration)
        values.append(value)

    def oracle_curve(self, w: np.ndarray, mu: np.ndarray, static: bool = False) -> None:
        self.stream.log(
            "/oracle/mean_reward", rr.LineStrips2D([np.stack([w, mu], axis=1)]), static=static
        )

    def iteration(
        self,
        weights: np.ndarray,
        reward: float,
        mean_reward: float,
        regret: float,
        estimate: np.ndarray,
        mean_weight: np.ndarray | None = None,
    ) -> None:
        """One iteration's scalars; `mean_weight`, the mean of the weights chosen so far (the
        paper's best-weight estimate), where given."""
        for k, (name, w, e) in enumerate(zip(self.skills, weights, estimate, strict=True)):
            self._scalar(f"/bandit/weight/{name}", float(w))
            self._scalar(f"/bandit/estimate/{name}", float(e))
            if mean_weight is not None:
                self._scalar(f"/bandit/mean_weight/{name}", float(mean_weight[k]))
        for name, w in self.best_weights.items():
            self._scalar(f"/oracle/best_weight/{name}", w)
        self._scalar("/bandit/reward", reward)
        self._scalar("/bandit/mean_reward", mean_reward)
        self._scalar("/bandit/regret", regret)

    def arms(self, counts: np.ndarray, arms: np.ndarray) -> None:
        """Selection counts of the arms [n_arms, n_skills], one bar per arm at its first weight
        (more than two skills: at its index)."""
        arms = np.asarray(arms)
        at = arms[:, 0] if arms.shape[1] == 2 else np.arange(len(arms), dtype=np.float64)
        bars = rr.BarChart(np.asarray(counts, dtype=np.float64), abscissa=at)
        self.stream.log("/bandit/arms", bars)

    def context(self, x: np.ndarray) -> None:
        self.stream.log("/bandit/context", rr.BarChart(np.asarray(x, dtype=np.float64)))

    def hoo_tree(self, tree: dict[str, np.ndarray]) -> None:
        """HOO's `info()`: one box per node, its w interval on x and its depth on y."""
        lo, hi, depth = tree["lo"][:, 0], tree["hi"][:, 0], tree["depth"]
        mean = np.nan_to_num(tree["mean"], nan=0.0)
        colours = shade((mean - mean.min()) / max(np.ptp(mean), 1e-9))
        self.stream.log(
            "/bandit/hoo/tree",
            rr.Boxes2D(
                centers=np.stack([(lo + hi) / 2, depth + 0.5], axis=1),
                sizes=np.stack([hi - lo, np.full_like(lo, 0.9)], axis=1),
                colors=colours,
            ),
            rr.AnyValues(
                count=tree["count"].astype(np.float64),
                mean=tree["mean"],
                u_value=tree["U"],
                b_value=tree["B"],
            ),
        )

    def zooming_arms(self, arms: dict[str, np.ndarray]) -> None:
        w = np.asarray(arms["points"]).reshape(len(arms["counts"]), -1)[:, 0]
        points = np.stack([w, np.nan_to_num(arms["means"])], axis=1)
        self.stream.log(
            "/bandit/zooming/arms",
            rr.Points2D(points, radii=arms["radii"]),
            rr.AnyValues(count=arms["counts"].astype(np.float64)),
        )

    def value_maps(self, maps: dict[str, np.ndarray]) -> None:
        """Per-cell values [58] of the layout, for each skill and "composed"."""
        low = min(float(m.min()) for m in maps.values())
        high = max(float(m.max()) for m in maps.values())
        for name, values in maps.items():
            self.stream.log(f"/q/{name}", rr.Image(value_map_image(values, low, high)))

    def frame(self, frame: np.ndarray, action: int | None) -> None:
        """One env step of a recorded episode: the frame seen, and the action taken on it."""
        self.stream.set_time("step", sequence=self.step)
        self.stream.log("/env/frame", rr.Image(frame))
        if action is not None:
            self.stream.log("/env/action", rr.TextLog(ACTION_NAMES[action]))
        self.step += 1

    def flush(self) -> None:
        """Write what is logged; batched, the held series go out as one column each."""
        for entity, (iterations, values) in self._series.items():
            self.stream.send_columns(
                entity,
                indexes=[rr.TimeColumn("iteration", sequence=iterations)],
                columns=rr.Scalars.columns(scalars=values),
            )
        self._series.clear()
        self.stream.flush()

    def close(self) -> None:
        self.flush()
        self.stream.disconnect()


def training_curves(path: str | Path, task: str) -> Callable[[int, dict[str, float]], None]:
    """A logger of training curves to the .rrd `path`: `log(env_step, {name: value})` writes
    /train/<name> on the timeline `env_step`, flushed at once."""
    stream = rr.RecordingStream(f"{APP_ID}-train", recording_id=new_recording_id(f"train-{task}"))
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    stream.save(path)

    def log(step: int, scalars: dict[str, float]) -> None:
        stream.set_time("env_step", sequence=step)
        for name, value in scalars.items():
            stream.log(f"/train/{name}", rr.Scalars(value))
        stream.flush()

    return log
