"""A training run's Rerun recording (.rrd), written by `TrainingRecording` (`lab train`).

Timelines: `env_step` (environment steps of training, summed over the batched games) and `step`
(steps of the recorded greedy episodes, counted across them). Entities:

    /config                   static TextDocument: the training command, its settings, the soft
                              DQN hyperparameters, the held-out layouts' seed and versions (JSON)
    /train/episode_return     Scalars: the mean return of the last 100 training episodes
                              (epsilon-greedy, on training's own layouts)
    /train/loss               Scalars: the TD loss (Huber) of the last update
    /train/epsilon            Scalars: the exploration rate
    /train/steps_per_second   Scalars: env steps per second of training so far (the evaluations
                              below left out)
    /train/greedy_success     Scalars, in [0, 1]: the fraction of held-out layouts whose greedy
                              episode picks up a goal object (an evaluation during training)
    /train/greedy_return      Scalars: the mean return of those greedy episodes
    /train/optimal_return     Scalars: the optimal mean return on those layouts (shortest paths)
    /train/q_error            Scalars: mean |Q - Q*| over their free cells and actions, Q* exact
    /train/episode/frame      Image: each frame of the greedy episode from the first held-out
                              layout, at each evaluation (timelines env_step and step)
    /train/episode/action     TextLog: the action taken on each of those frames
    /train/episode/outcome    TextLog: when the episode was played (first frame), and what it
                              picked up with what return (last frame)
    /evaluation               static TextDocument: the scores after training (JSON), once known

The series are named and coloured (static SeriesLines; the greedy ones in the skill's object
colour), and the default blueprint saved with the file shows the returns and the success rate
side by side, the loss beside |Q - Q*|, epsilon beside steps/s, and the episodes' frames. What is
logged reaches the file (and a viewer it streams to) within `lab.record.sinks.FLUSH_SECONDS`;
the finished file is compacted (`lab.record.sinks.compact`).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import rerun as rr
import rerun.blueprint as rrb

from lab.env.game import ACTION_NAMES, OBJECTS, parse_task
from lab.oracle.evaluate import Episode
from lab.record.blueprint import series
from lab.record.palette import skill_colours
from lab.record.sinks import APP_ID, batcher, compact, flush, new_recording_id
from lab.record.writer import GREY

SERIES = {
    "episode_return": "training episodes (mean of the last 100)",
    "greedy_return": "greedy, held-out layouts",
    "optimal_return": "optimal, held-out layouts",
    "greedy_success": "greedy success rate, held-out layouts",
    "loss": "TD loss (Huber)",
    "q_error": "mean |Q - Q*|, held-out layouts",
    "epsilon": "epsilon",
    "steps_per_second": "env steps per second",
}
"""Each /train/<name> series and the name it is drawn with."""


def file_name(task: str) -> str:
    """A task as a file name: its goal objects joined by + (purple_circle+beige_square)."""
    return "+".join(parse_task(task))


def blueprint() -> rrb.Blueprint:
    """The default layout: the greedy episodes and the configuration left, the curves right."""
    returns = ["/train/episode_return", "/train/greedy_return", "/train/optimal_return"]
    curves = rrb.Grid(
        series(contents=returns, name="return: training, greedy and optimal"),
        series(
            origin="/train/greedy_success",
            name="greedy success on held-out layouts",
            axis_y=rrb.ScalarAxis(range=(0.0, 1.0)),
        ),
        series(origin="/train/loss", name="TD loss"),
        series(origin="/train/q_error", name="mean |Q - Q*| on held-out layouts"),
        series(origin="/train/epsilon", name="exploration rate epsilon"),
        series(origin="/train/steps_per_second", name="env steps per second"),
        grid_columns=2,
    )
    episode = rrb.Vertical(
        rrb.Spatial2DView(origin="/train/episode", name="greedy episode (timeline step plays it)"),
        rrb.TextLogView(origin="/train/episode", name="its actions and outcome"),
        rrb.Tabs(
            rrb.TextDocumentView(origin="/config", name="configuration"),
            rrb.TextDocumentView(origin="/evaluation", name="evaluation after training"),
        ),
        row_shares=[3, 2, 2],
    )
    return rrb.Blueprint(
        rrb.Horizontal(episode, curves, column_shares=[2, 3]),
        rrb.TimePanel(timeline="env_step", state="collapsed"),
        collapse_panels=True,
    )


class TrainingRecording:
    """Writes one training of the skill of `task` to the .rrd `path` (and streams it to the
    viewer at the gRPC URL `stream_to`, if given: `lab.record.live`); a context manager that
    closes it. `log` is `skills.train`'s `log`; `episode` records a greedy episode."""

    def __init__(
        self,
        path: str | Path,
        task: str,
        config: dict[str, Any],
        stream_to: str | None = None,
    ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        run_id = new_recording_id(f"train-{file_name(task)}")
        self.stream = rr.RecordingStream(
            f"{APP_ID}-train", recording_id=run_id, batcher_config=batcher()
        )
        self.stream.set_log_time_enabled(False)  # its timelines are env_step and step
        self.viewer = stream_to
        sinks = [rr.FileSink(str(self.path))] + ([rr.GrpcSink(stream_to)] if stream_to else [])
        rr.set_sinks(*sinks, default_blueprint=blueprint(), recording=self.stream)
        self.stream.log("/config", rr.TextDocument(json.dumps(config, indent=2)), static=True)
        colour = skill_colours([task])[task]
        light = skill_colours([task], 0.6)[task]
        colours = {"greedy_return": colour, "greedy_success": colour, "q_error": colour}
        colours.update(episode_return=light, optimal_return=GREY)
        for entity, label in SERIES.items():
            line = rr.SeriesLines(names=label, colors=colours.get(entity))
            self.stream.log(f"/train/{entity}", line, static=True)
        self.step = 0

    def log(self, env_step: int, scalars: dict[str, float]) -> None:
        """Each scalar at `env_step`, as /train/<name>."""
        self.stream.reset_time()
        self.stream.set_time("env_step", sequence=env_step)
        for name, value in scalars.items():
            self.stream.log(f"/train/{name}", rr.Scalars(float(value)))

    def episode(self, env_step: int, episode: Episode) -> None:
        """A greedy episode played after `env_step` env steps: its frames and actions, each on
        the next `step`."""
        self.stream.reset_time()
        self.stream.set_time("env_step", sequence=env_step)
        last = len(episode.actions) - 1
        for k, (frame, action) in enumerate(zip(episode.frames, episode.actions, strict=True)):
            self.stream.set_time("step", sequence=self.step)
            if k == 0:
                text = f"greedy, from the first held-out layout, after {env_step} env steps"
                self.stream.log("/train/episode/outcome", rr.TextLog(text))
            self.stream.log("/train/episode/frame", rr.Image(frame))
            self.stream.log("/train/episode/action", rr.TextLog(ACTION_NAMES[int(action)]))
            if k == last:
                self.stream.log("/train/episode/outcome", rr.TextLog(outcome(episode)))
            self.step += 1

    def evaluation(self, scores: dict[str, Any]) -> None:
        """The scores after training."""
        self.stream.log("/evaluation", rr.TextDocument(json.dumps(scores, indent=2)), static=True)

    def close(self) -> None:
        """Write out what is logged, end the recording and compact it; a viewer gone away is
        told (the file is whole all the same)."""
        gone = flush(self.stream, self.viewer)
        if gone:
            print(f"warning: the viewer went away ({gone}); {self.path} is whole", file=sys.stderr)
        self.stream.disconnect()
        compact(self.path)

    def __enter__(self) -> TrainingRecording:
        return self

    def __exit__(self, *raised: object) -> None:
        self.close()


def outcome(episode: Episode) -> str:
    """What a greedy episode came to, in words."""
    steps = len(episode.actions)
    if episode.collected < 0:
        return f"nothing picked up in {steps} steps (a greedy loop): return {episode.reward:.2f}"
    picked = OBJECTS[episode.collected].replace("_", " ")
    return f"picked up the {picked} after {steps} steps: return {episode.reward:.2f}"
