"""A run's Rerun recording (.rrd): the entity paths of the design, written by `RunRecording`.

Timelines: `iteration` (Algorithm 1's t) and `step` (env steps of the run, counted across its
episodes). Entities:

    /config                   static TextDocument: the run's whole configuration as JSON
                              (bandit, parameters, seed, preset, skills, versions, the oracle's
                              best weight and curve)
    /oracle/mean_reward       static LineStrips2D: points (w, mu(w)), the true expected return
                              (context-free presets; contextual runs log it for x_t, with x_t)
    /oracle/curve/**          the same curve drawn to be read (two skills): mu(w) stretched to
                              a square, higher up (`line`), its range labelled (`range`), w* a
                              vertical line (`best`, `best_label`), and the bandit's estimate
                              moving on it (`estimate`, on the iterations it changes)
    /bandit/weight/<skill>    Scalars: the weight w_t of each skill
    /bandit/reward            Scalars: R_t, the episode's return under the preference
    /bandit/mean_reward       Scalars: the running mean of R_1..R_t
    /bandit/regret            Scalars: cumulative regret, sum_s mu*(x_s) - mu(w_s, x_s)
    /bandit/estimate/<skill>  Scalars: the bandit's current best-weight estimate (HOO and
                              Zooming: the end of the most-played path)
    /bandit/mean_weight/<skill> Scalars: the mean of the weights chosen so far (the paper's
                              estimate of the best weight)
    /oracle/best_weight/{low,midpoint,high}  Scalars: the weights of the first skill tied for
                              best (within a standard error), logged every LINE_EVERY iterations
                              and at the end, so that they draw as lines beside the estimates
                              (context-free presets);
                              with more than two skills /oracle/best_weight/<skill> instead, the
                              centre of the tied weight vectors
    /bandit/arms              BarChart: arm-selection counts (finite and contextual bandits), at
                              abscissa w, each arm's first weight, as wide as the arms' spacing
                              (more than two skills: at the arm's index in the simplex grid; a
                              sweep: at each checkpoint)
    /bandit/context           BarChart: the context x_t (contextual presets), on iterations that
                              record frames
    /bandit/hoo/tree          Boxes2D: HOO's nodes, interval [lo, hi) of w by depth (w stretched
                              by TREE_WIDTH, the root on top), coloured by mean; AnyValues lo,
                              hi, depth, count, mean, u_value, b_value per node; the whole tree
                              after the expansion of an iteration that records frames, once it
                              has TREE_GROWTH times the nodes last drawn (every iteration while
                              it is small), and as the run ends
    /bandit/hoo/axis          static Points2D: the w axis's labels under the tree
    /bandit/zooming/arms      Points2D: Zooming's active arms, w across and mean up (stretched
                              to CURVE_SIZE), with radii; AnyValues w, mean, count; on
                              iterations that record frames
    /env/frame                EncodedImage: the 84x84 RGB frame as PNG, lossless (episodes that
                              carry frames; a flat-colour frame takes about 470 bytes)
    /env/action               TextLog: the action taken
    /q/<skill>, /q/composed   DepthImage [row, col]: the layout's value map, max_a Q of every
                              cell (walls NaN), one colour range for all maps (viridis: low
                              purple, high yellow); hovering shows values
    /q/<skill>/walls          static Image: the walls over the map in the game's colour, the
                              rest clear

What is logged reaches the file within `lab.record.sinks.FLUSH_SECONDS`, so a killed run loses
at most that, and `lab.record.reader.read_chunks` reads what it left, even a file cut
mid-message; a run that ends is compacted (`lab.record.sinks.compact`). With
`stream_to`, the recording also streams to a viewer's gRPC server (`lab.record.live`); a
viewer gone away leaves the file whole.

A run resumed from a checkpoint taken before iteration t rewrites its file with what it held
before t and goes on from there (`RunRecording(..., keep_before=t)`); the rewrite goes to a
file beside it that then replaces it, so a kill never loses what it held.
"""

from __future__ import annotations

import io
import json
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
import PIL.Image
import rerun as rr

from lab.env.game import ACTION_NAMES, FREE_CELLS, SIZE, WALL, WALL_COLOUR
from lab.record.blueprint import blueprint
from lab.record.palette import shade, skill_colours
from lab.record.reader import recording_id, rows_before
from lab.record.sinks import APP_ID, batcher, compact, flush, new_recording_id

GREY = (150, 150, 150)
BEST_COLOUR = (90, 90, 90)
TREE_WIDTH = 16.0
"""HOO's tree is drawn with w in [0, 1] stretched to this width, each depth one unit high."""
LINE_EVERY = 16
"""The oracle's constant best weights are logged every this many iterations: enough points
for a line in a time series."""
TREE_GROWTH = 1.02
"""HOO's tree is drawn again once it has grown by this factor: every iteration while it is
small, then ever more rarely, so that a long run's file does not grow with the square of its
length (one node an iteration, the whole tree each time)."""
CURVE_SIZE = 10.0
"""The mu(w) view's square: w in [0, 1] and mu's range each stretched to this size."""
ESTIMATE_RADIUS = 0.2
"""The radius of the bandit's estimate of w* drawn on the mu(w) curve."""


WALLS = np.zeros((SIZE, SIZE, 4), dtype=np.uint8)
WALLS[WALL] = (*WALL_COLOUR, 255)
"""The walls drawn over a value map, in the game's colour; the free cells clear."""
WALLS_OPACITY = 0.99
"""Below 1: at an opacity of 1 the viewer (0.41) draws an image opaque, ignoring its alpha."""


class RunRecording:
    """Writes one run to one .rrd file; every method logs at the current iteration.

    With `keep_before=t`, an existing file at `path` is rewritten with what it recorded before
    iteration t (a resumed run), instead of being started afresh. `batched` holds what is logged
    in memory until `flush()` (a sweep flushes at its checkpoints), and sends each scalar series,
    and the estimate's markers on the mu(w) curve, as one column then; otherwise what is logged
    reaches the file within FLUSH_SECONDS.
    `stream_to`, a gRPC URL, streams the recording to a viewer as well (`lab.record.live`).
    """

    def __init__(
        self,
        path: str | Path,
        config: dict[str, Any],
        keep_before: int | None = None,
        batched: bool = False,
        stream_to: str | None = None,
    ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        resumed = keep_before is not None and self.path.exists()
        kept = rows_before(self.path, keep_before) if resumed else []
        self.skills: list[str] = list(config["skills"])
        # Its own id, so that runs of one name stay apart in one viewer; a resumed run keeps its.
        run_id = (recording_id(self.path) if resumed else None) or new_recording_id(config["name"])
        self.stream = rr.RecordingStream(
            APP_ID, recording_id=run_id, batcher_config=batcher(batched)
        )
        self.stream.set_log_time_enabled(False)  # its timelines are iteration and step
        contextual = bool(config.get("contextual"))
        # A resumed file is rewritten beside itself, then renamed over the old one: a kill
        # meanwhile leaves the old file whole (the stream goes on writing to the renamed file).
        target = self.path.with_name(self.path.name + ".partial") if resumed else self.path
        self.stream_to = stream_to
        self._viewer_gone, self._tree_axis, self._tree_nodes = False, False, 0
        self._curve = (np.zeros(0), np.zeros(0))
        self._estimate_drawn = float("nan")
        self._walls_drawn: set[str] = set()
        sinks = [rr.FileSink(str(target))] + ([rr.GrpcSink(stream_to)] if stream_to else [])
        layout = blueprint(self.skills, contextual, config["bandit"])
        rr.set_sinks(*sinks, default_blueprint=layout, recording=self.stream)
        self.stream.log("/config", rr.TextDocument(json.dumps(config, indent=2)), static=True)
        oracle = config.get("oracle", {})
        if "w" in oracle:
            w, mu = np.asarray(oracle["w"]), np.asarray(oracle["mu"])
            self.oracle_curve(w, mu, oracle.get("best_weight"), static=True)
        styles = {  # greys and red: apart from every skill's colour
            "/bandit/reward": ("R_t", (175, 175, 175)),
            "/bandit/mean_reward": ("mean R", (40, 40, 40)),
            "/bandit/regret": ("regret", (200, 50, 40)),
        }
        for entity, (name, colour) in styles.items():
            self.stream.log(entity, rr.SeriesLines(names=name, colors=colour), static=True)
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
            self._flush_stream()
            os.replace(target, self.path)
        self.step = 0
        self.batched = batched
        self._iteration = 0
        self._series: dict[str, tuple[list[int], list[float]]] = {}
        self._estimates: list[tuple[int, float]] = []  # batched: (iteration, estimate) held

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

    def oracle_curve(
        self, w: np.ndarray, mu: np.ndarray, best: float | None = None, static: bool = False
    ) -> None:
        """The true expected return mu(w) of each w (two skills), with w* = `best` (default: the
        w of the highest mu): as points (w, mu), and drawn to be read below /oracle/curve."""
        self.stream.log(
            "/oracle/mean_reward", rr.LineStrips2D([np.stack([w, mu], axis=1)]), static=static
        )
        self._curve = (np.asarray(w), np.asarray(mu))
        best = float(w[np.argmax(mu)]) if best is None else best
        low, high = float(mu.min()), float(mu.max())
        at_best = float(np.interp(best, w, mu))
        side, below = -0.3 * CURVE_SIZE, 1.2 * CURVE_SIZE
        corners = [(side, 0.0), (side, CURVE_SIZE), (0.0, below), (CURVE_SIZE, below)]
        labels = [f"mu max {high:.4f}", f"mu min {low:.4f}", "w 0", "w 1"]
        x = best * CURVE_SIZE
        best_label = f"w* {best:.2f}, mu {at_best:.4f}"
        for entity, archetype in (
            ("line", rr.LineStrips2D([self._on_curve(w, mu)], colors=GREY)),
            ("range", rr.Points2D(corners, labels=labels, radii=0.05, colors=GREY)),
            ("best", rr.LineStrips2D([[(x, 0.0), (x, CURVE_SIZE)]], colors=BEST_COLOUR)),
            ("best_label", rr.Points2D((x, 1.08 * CURVE_SIZE), labels=best_label, radii=0.05)),
        ):
            self.stream.log(f"/oracle/curve/{entity}", archetype, static=static)

    def _on_curve(self, w: np.ndarray | float, mu: np.ndarray | float) -> np.ndarray:
        """Points (w, mu) in the mu(w) view's square: w across, the higher mu the higher up."""
        low, high = float(self._curve[1].min()), float(self._curve[1].max())
        level = (np.asarray(mu) - low) / max(high - low, 1e-12)
        return np.stack([np.asarray(w) * CURVE_SIZE, (1 - level) * CURVE_SIZE], axis=-1)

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
        if self._iteration % LINE_EVERY == 0:
            self._best_weight_lines()
        self._scalar("/bandit/reward", reward)
        self._scalar("/bandit/mean_reward", mean_reward)
        self._scalar("/bandit/regret", regret)
        if self.best_weights and len(self.skills) == 2:  # a context-free curve
            at = float(estimate[0])
            if at == self._estimate_drawn:
                return
            self._estimate_drawn = at
            if self.batched:
                self._estimates.append((self._iteration, at))
            else:
                points, labels, colour = self._estimate_marker(np.array([at]))
                marker = rr.Points2D(points, labels=labels, radii=ESTIMATE_RADIUS, colors=colour)
                self.stream.log("/oracle/curve/estimate", marker)

    def _estimate_marker(
        self, at: np.ndarray
    ) -> tuple[np.ndarray, list[str], tuple[int, int, int]]:
        """Where the bandit's estimates `at` of w* lie on the mu(w) curve, their labels, and
        their colour (the first skill's)."""
        w, mu = self._curve
        points = self._on_curve(at, np.interp(at, w, mu))
        colour = skill_colours(self.skills)[self.skills[0]]
        return points, [f"estimate {a:.2f}" for a in at], colour

    def _best_weight_lines(self) -> None:
        for name, w in self.best_weights.items():
            self._scalar(f"/oracle/best_weight/{name}", w)

    def arms(self, counts: np.ndarray, arms: np.ndarray) -> None:
        """Selection counts of the arms [n_arms, n_skills], one bar per arm at its first weight,
        as wide as the arms' spacing (more than two skills: at its index, one wide)."""
        arms = np.asarray(arms)
        two = arms.shape[1] == 2
        at = arms[:, 0] if two else np.arange(len(arms), dtype=np.float64)
        width = float(np.min(np.diff(np.sort(at)))) if two and len(at) > 1 else 1.0
        counts = np.asarray(counts, dtype=np.float64)
        widths = np.full(len(at), 0.9 * width)
        bars = rr.BarChart(counts, abscissa=at, widths=widths, color=BEST_COLOUR)
        self.stream.log("/bandit/arms", bars)

    def context(self, x: np.ndarray) -> None:
        self.stream.log("/bandit/context", rr.BarChart(np.asarray(x, dtype=np.float64)))

    def hoo_tree(self, tree: dict[str, np.ndarray], final: bool = False) -> None:
        """HOO's `info()`: one box per node, its w interval across (stretched by TREE_WIDTH) and
        its depth down; hovering a box shows its interval, count, mean, U and B. Drawn once it
        has TREE_GROWTH times the nodes last drawn, or if `final` and it changed since."""
        lo, hi, depth = tree["lo"][:, 0], tree["hi"][:, 0], tree["depth"]
        due = len(lo) >= self._tree_nodes * TREE_GROWTH
        if not (due or (final and len(lo) != self._tree_nodes)):
            return
        self._tree_nodes = len(lo)
        mean = np.nan_to_num(tree["mean"], nan=0.0)
        colours = shade((mean - mean.min()) / max(np.ptp(mean), 1e-9))
        if not self._tree_axis:
            ticks = np.linspace(0.0, 1.0, 5)
            self.stream.log(
                "/bandit/hoo/axis",
                rr.Points2D(
                    np.stack([ticks * TREE_WIDTH, np.full(5, -1.5)], axis=1),
                    labels=[f"w {t:g}" for t in ticks],
                    radii=0.05,
                    colors=GREY,
                ),
                static=True,
            )
            self._tree_axis = True
        self.stream.log(
            "/bandit/hoo/tree",
            rr.Boxes2D(
                centers=np.stack([(lo + hi) / 2 * TREE_WIDTH, depth + 0.5], axis=1),
                sizes=np.stack([(hi - lo) * TREE_WIDTH, np.full_like(lo, 0.9)], axis=1),
                colors=colours,
            ),
            rr.AnyValues(
                lo=lo,
                hi=hi,
                depth=depth.astype(np.float64),
                count=tree["count"].astype(np.float64),
                mean=tree["mean"],
                u_value=tree["U"],
                b_value=tree["B"],
            ),
        )

    def zooming_arms(self, arms: dict[str, np.ndarray]) -> None:
        """Zooming's active arms: w across, the mean return up (drawn in the mu(w) view's
        square, its range the arms'), each with its radius; hovering shows w, mean, count."""
        w = np.asarray(arms["points"]).reshape(len(arms["counts"]), -1)[:, 0]
        mean = np.nan_to_num(arms["means"])
        low, high = float(mean.min()), float(mean.max())
        level = (mean - low) / max(high - low, 1e-12)
        points = np.stack([w * CURVE_SIZE, (1 - level) * CURVE_SIZE], axis=1)
        self.stream.log(
            "/bandit/zooming/arms",
            rr.Points2D(points, radii=np.asarray(arms["radii"]) * CURVE_SIZE),
            rr.AnyValues(w=w, mean=mean, count=arms["counts"].astype(np.float64)),
        )

    def value_maps(self, maps: dict[str, np.ndarray]) -> None:
        """Per-cell values [58] of the layout, for each skill and "composed", as depth images
        [row, col] (walls NaN, drawn over) sharing one colour range."""
        low = min(float(m.min()) for m in maps.values())
        high = max(float(m.max()) for m in maps.values())
        for name, values in maps.items():
            grid = np.full(SIZE * SIZE, np.nan, dtype=np.float32)
            grid[FREE_CELLS] = values
            image = rr.DepthImage(
                grid.reshape(SIZE, SIZE), meter=1.0, colormap="viridis", depth_range=(low, high)
            )
            self.stream.log(f"/q/{name}", image)
            if name not in self._walls_drawn:
                self.stream.log(
                    f"/q/{name}/walls", rr.Image(WALLS, opacity=WALLS_OPACITY), static=True
                )
                self._walls_drawn.add(name)

    def frame(self, frame: np.ndarray, action: int | None) -> None:
        """One env step of a recorded episode: the frame seen, and the action taken on it."""
        self.stream.set_time("step", sequence=self.step)
        png = io.BytesIO()
        PIL.Image.fromarray(frame).save(png, format="PNG", compress_level=6)
        self.stream.log(
            "/env/frame", rr.EncodedImage(contents=png.getvalue(), media_type="image/png")
        )
        if action is not None:
            self.stream.log("/env/action", rr.TextLog(ACTION_NAMES[action]))
        self.step += 1

    def _flush_stream(self) -> None:
        """Flush to every sink; a viewer gone away is told once, and the file goes on."""
        gone = flush(self.stream, self.stream_to)
        if gone and not self._viewer_gone:
            print(
                f"warning: the viewer at {self.stream_to} went away ({gone}); the recording"
                f" goes on to {self.path} alone",
                file=sys.stderr,
            )
            self._viewer_gone = True

    def flush(self) -> None:
        """Write what is logged; batched, the held series go out as one column each."""
        for entity, (iterations, values) in self._series.items():
            self.stream.send_columns(
                entity,
                indexes=[rr.TimeColumn("iteration", sequence=iterations)],
                columns=rr.Scalars.columns(scalars=values),
            )
        self._series.clear()
        if self._estimates:  # one marker an iteration, as the unbatched log gives them
            iterations, at = zip(*self._estimates, strict=True)
            points, labels, colour = self._estimate_marker(np.array(at))
            markers = rr.Points2D.columns(
                positions=points,
                labels=labels,
                radii=np.full(len(at), ESTIMATE_RADIUS),
                colors=np.tile(colour, (len(at), 1)),
            )
            self.stream.send_columns(
                "/oracle/curve/estimate",
                indexes=[rr.TimeColumn("iteration", sequence=iterations)],
                columns=markers,
            )
            self._estimates.clear()
        self._flush_stream()

    def close(self, compacted: bool = True) -> None:
        """The best-weight lines to the last iteration, everything written, then the file
        compacted (``compacted=False``: left to the caller, who compacts many at once)."""
        self._best_weight_lines()
        self.flush()
        self.stream.disconnect()
        if compacted:
            compact(self.path)
