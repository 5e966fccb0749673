"""A sweep's runs (`lab.loop.paper`'s grid x seeds) as groups, each group one `Runs`.

Each group is one `lab.loop.runs.Runs`, so one batched env step and one forward pass per skill
serve all its runs. The local executor splits the runs into one group per worker process
(`lab.loop.processes`; one group of every run, in the driver, with one worker), of about equal
cost, each algorithm's runs together where it can (`parts`): runs of one continuous bandit
choose the same new weights, which the truth then plays once. The Ray executor runs one group
per algorithm as a Ray task. A run's results do not depend on its group, so every executor and
every number of workers gives the same results.

A group checkpoints its state (`Runs.state_dict`) to DIR/checkpoints/<group>.json every
`checkpoint_every` iterations. Each run resumes from its latest checkpointed state, whichever
group saved it (`saved_runs`): a sweep may be resumed by another executor, or with another
number of workers; runs saved at different iterations go into different groups.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import lab
import skills
from lab.loop.results import RunResult
from lab.loop.runs import Runs
from lab.loop.sources import SkillSource
from lab.loop.specs import RunSpec
from lab.loop.truth import Truth


class GroupSettings(Protocol):
    """What a group's runs are made with (the settings of `lab sweep`)."""

    iterations: int
    frames_every: int
    checkpoint_every: int
    max_steps: int
    threads: int

    def open_source(self) -> SkillSource: ...

    def open_truth(self, source: SkillSource, say: Callable[[str], None]) -> Truth: ...

    def stream_url(self) -> str | None: ...


@dataclass(frozen=True)
class Group:
    """Runs advanced together, by one process; the unit of work of an executor."""

    name: str
    specs: tuple[RunSpec, ...]
    directory: Path
    settings: GroupSettings
    config: dict[str, Any]
    """what every run's recording stores of the sweep"""

    @property
    def checkpoint(self) -> Path:
        return self.directory / "checkpoints" / f"{self.name}.json"


RUN_COST = {"hoo": 1.8, "linucb": 1.4, "lints": 1.3}
"""What a run of these bandits costs in a sweep against a run of another (1), measured: each
algorithm's 25 runs of Table 1, by themselves for 1,000 iterations with the shipped skills, took
38.3 s (HOO), 29.2 s (LinUCB), 27.4 s (LinTS) and 19.9 to 22.3 s (the other five) of CPU."""


def groups(
    specs: list[RunSpec],
    executor: str,
    directory: Path,
    settings: GroupSettings,
    config: dict[str, Any],
    workers: int = 1,
) -> list[Group]:
    """Local: `workers` parts of about equal cost (`parts`; one group, "all", for one worker).
    Ray: a group per algorithm. Runs checkpointed at different iterations go into groups of
    their own (named GROUP.at<t>)."""
    if executor == "local" and min(workers, len(specs)) == 1:
        named = {"all": specs}
    elif executor == "local":
        found = parts(specs, min(workers, len(specs)))
        named = {f"part{k + 1}of{len(found)}": part for k, part in enumerate(found)}
    else:
        algorithms = dict.fromkeys(spec.bandit for spec in specs)
        named = {name: [s for s in specs if s.bandit == name] for name in algorithms}
    saved = saved_runs(directory / "checkpoints")
    made = []
    for name, part in named.items():
        at: dict[int, list[RunSpec]] = {}
        for spec in part:
            at.setdefault(saved[spec.name][0] if spec.name in saved else 0, []).append(spec)
        for t, runs in sorted(at.items()):
            label = name if len(at) == 1 else f"{name}.at{t}"
            made.append(Group(label, tuple(runs), directory, settings, config))
    return made


def parts(specs: list[RunSpec], k: int) -> list[list[RunSpec]]:
    """The runs in k parts of about equal cost (`RUN_COST`), each algorithm's runs kept together
    where that leaves enough pieces (its runs choose alike, so the truth plays each of their new
    weights once): pieces are the algorithms' runs, the costliest halved (by seed) while there
    are fewer than k; then each piece, costliest first, joins the cheapest part so far."""

    def cost(piece: list[RunSpec]) -> float:
        return sum(RUN_COST.get(spec.bandit, 1.0) for spec in piece)

    algorithms = dict.fromkeys(spec.bandit for spec in specs)
    pieces = [[s for s in specs if s.bandit == name] for name in algorithms]
    while len(pieces) < k:
        largest = max((p for p in pieces if len(p) > 1), key=cost)
        pieces.remove(largest)
        by_seed = sorted(largest, key=lambda spec: spec.seed)
        half = len(by_seed) // 2
        pieces += [by_seed[:half], by_seed[half:]]
    made: list[list[RunSpec]] = [[] for _ in range(k)]
    for piece in sorted(pieces, key=cost, reverse=True):
        min(made, key=cost).extend(piece)
    order = {spec.name: i for i, spec in enumerate(specs)}
    return [sorted(part, key=lambda spec: order[spec.name]) for part in made]


def saved_runs(checkpoints: Path) -> dict[str, tuple[int, dict[str, Any]]]:
    """Each run's latest checkpointed iteration and state, over every group's checkpoint."""
    found: dict[str, tuple[int, dict[str, Any]]] = {}
    for path in sorted(checkpoints.glob("*.json")):
        state = json.loads(path.read_text())
        for run in state["runs"]:
            if state["t"] > found.get(run["name"], (-1, None))[0]:
                found[run["name"]] = (state["t"], run)
    return found


def saved_state(group: Group) -> dict[str, Any] | None:
    """The state a group resumes from (its runs' latest checkpointed states), or None to start
    afresh."""
    found = saved_runs(group.checkpoint.parent)
    names = [spec.name for spec in group.specs]
    if not any(name in found for name in names):
        return None
    at = {found[name][0] if name in found else 0 for name in names}
    if len(at) > 1:
        raise ValueError(
            f"the checkpoints in {group.checkpoint.parent} hold the runs of group {group.name} "
            f"at different iterations ({', '.join(map(str, sorted(at)))}): resume the sweep "
            "with the same command, whose groups keep them apart"
        )
    return {"t": at.pop(), "runs": [found[name][1] for name in names]}


def run_group(
    group: Group,
    advanced: Callable[[str, int], None] = lambda name, t: None,
    say: Callable[[str], None] = lambda line: None,
) -> list[RunResult]:
    """Run (or resume) a group to the end; each run's results. `advanced(group, t)` hears
    each iteration done, `say` the truth's start-up."""
    settings = group.settings
    state = saved_state(group)
    done = state is not None and state["t"] >= settings.iterations  # its recordings are whole
    with skills.use_threads(settings.threads):
        source = settings.open_source()
        truth = settings.open_truth(source, say)
        every = settings.frames_every
        runs = Runs(
            list(group.specs),
            source,
            truth,
            settings.max_steps,
            record_to=lambda spec: None if done else group.directory / "runs" / f"{spec.name}.rrd",
            frames=lambda t: every > 0 and t % every == 0,
            config={"iterations": settings.iterations, "sweep": group.config},
            state=state,
            batched=True,
            stream_to=settings.stream_url(),
        )
        advanced(group.name, runs.t)
        try:
            while runs.t < settings.iterations:
                runs.step_all()
                advanced(group.name, runs.t)
                if runs.t % settings.checkpoint_every == 0 or runs.t == settings.iterations:
                    runs.flush()  # the recordings hold everything the checkpoint does
                    save_checkpoint(group.checkpoint, runs.state_dict())
        finally:
            runs.close()
    return [runs.result(i) for i in range(len(runs.specs))]


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    """Write atomically: a kill mid-write leaves the previous checkpoint whole."""
    lab.write_atomically(path, json.dumps(state))
