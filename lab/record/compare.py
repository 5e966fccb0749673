"""Several runs side by side in one recording: what `lab replay` opens for more than one file.

The Rerun viewer shows one recording at a time. So that runs can be compared at a glance,
`comparison` copies each run's recording below /runs/<name> of a new one (its chunks as they
are, renamed), with a layout of its own: every run's cumulative regret, mean return and mean
chosen weight of its first skill overlaid in one plot each (a colour and the run's name per
run), and the game of the first MAX_GAMES runs side by side, each titled with its name.
"""

from __future__ import annotations

import re
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from lab.record.blueprint import series
from lab.record.reader import read_chunks, read_config
from lab.record.sinks import APP_ID, new_recording_id

MAX_GAMES = 6
"""Runs whose game is shown side by side (all runs are in the plots)."""
COLOURS = [
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
]  # fmt: skip
"""Each run's colour in the plots, in turn (matplotlib's tab10)."""


def run_name(path: Path) -> tuple[str, str]:
    """A recording's run name (its /config's, else the file's) and its first skill ("" if it
    has no lab run's /config)."""
    batches = [chunk.to_record_batch() for chunk in read_chunks(path, ["/config"])]
    try:
        config = read_config(path, batches)
    except ValueError:
        return path.stem, ""
    return str(config["name"]), str(config["skills"][0])


def distinct(names: list[str]) -> list[str]:
    """`names` made fit for an entity path and told apart: a repeated name gets -2, -3, ..."""
    seen: dict[str, int] = {}
    out = []
    for name in names:
        name = re.sub(r"[^A-Za-z0-9_.+=-]+", "_", name) or "run"
        seen[name] = seen.get(name, 0) + 1
        out.append(name if seen[name] == 1 else f"{name}-{seen[name]}")
    return out


def comparison_blueprint(names: list[str], first_skills: list[str]) -> rrb.Blueprint:
    def overlaid(entity: str, title: str) -> rrb.TimeSeriesView:
        return series(contents=[f"/runs/{n}/{entity}" for n in names], name=title)

    weights = [
        f"/runs/{n}/bandit/mean_weight/{s}" for n, s in zip(names, first_skills, strict=True) if s
    ]
    plots = [
        overlaid("bandit/regret", "cumulative regret, every run"),
        overlaid("bandit/mean_reward", "mean return, every run"),
        series(contents=weights, name="mean chosen w of each run's first skill"),
    ]
    games = [rrb.Spatial2DView(origin=f"/runs/{n}/env", name=n) for n in names[:MAX_GAMES]]
    return rrb.Blueprint(
        rrb.Vertical(rrb.Horizontal(*plots), rrb.Horizontal(*games), row_shares=[3, 2]),
        collapse_panels=True,
    )


def comparison(paths: list[Path], out: Path) -> list[str]:
    """Write the runs of `paths` side by side into the recording `out`; their names there."""
    named = [run_name(path) for path in paths]
    names, first_skills = distinct([n for n, _ in named]), [s for _, s in named]
    stream = rr.RecordingStream(APP_ID, recording_id=new_recording_id("comparison"))
    stream.save(out, default_blueprint=comparison_blueprint(names, first_skills))
    for k, (name, skill, path) in enumerate(zip(names, first_skills, paths, strict=True)):
        chunks = [c for c in read_chunks(path) if not c.entity_path.startswith("/__")]
        renamed = [c.with_entity_path(f"/runs/{name}{c.entity_path}") for c in chunks]
        rr.send_chunks(renamed, recording=stream)
        style = rr.SeriesLines(names=name, colors=COLOURS[k % len(COLOURS)])
        entities = ["bandit/regret", "bandit/mean_reward"]
        entities += [f"bandit/mean_weight/{skill}"] if skill else []
        for entity in entities:  # each run's lines in its colour and under its name
            stream.log(f"/runs/{name}/{entity}", style, static=True)
    stream.flush()
    stream.disconnect()
    return names
