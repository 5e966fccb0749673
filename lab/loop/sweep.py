"""A sweep's runs (`lab.loop.paper`'s grid x seeds) as groups, each group one `Runs`.

Each group is one `lab.loop.runs.Runs`, so one batched env step and one forward pass per skill
serve all its runs. The local executor runs one group of every run; the Ray executor runs one
group per algorithm as a Ray task. A run's results do not depend on its group, so both give
the same results.

A group checkpoints its state (`Runs.state_dict`) to DIR/checkpoints/<group>.json every
`checkpoint_every` iterations, and resumes from there: from its own checkpoint, or from its
runs' entries in the checkpoints another executor's groups left.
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


def groups(
    specs: list[RunSpec],
    executor: str,
    directory: Path,
    settings: GroupSettings,
    config: dict[str, Any],
) -> list[Group]:
    """Local: one group of every run. Ray: a group per algorithm."""
    if executor == "local":
        return [Group("all", tuple(specs), directory, settings, config)]
    algorithms = dict.fromkeys(spec.bandit for spec in specs)
    return [
        Group(name, tuple(s for s in specs if s.bandit == name), directory, settings, config)
        for name in algorithms
    ]


def saved_state(group: Group) -> dict[str, Any] | None:
    """The state a group resumes from: its checkpoint, or its runs' entries in other groups'
    checkpoints (a sweep resumed by another executor), or None to start afresh."""
    if group.checkpoint.exists():
        return json.loads(group.checkpoint.read_text())
    names = [spec.name for spec in group.specs]
    found: dict[str, tuple[int, dict[str, Any]]] = {}
    for path in sorted(group.checkpoint.parent.glob("*.json")):
        state = json.loads(path.read_text())
        found |= {run["name"]: (state["t"], run) for run in state["runs"] if run["name"] in names}
    if not found:
        return None
    at = {t for t, _ in found.values()}
    if len(found) < len(names) or len(at) > 1:
        raise ValueError(
            f"the checkpoints in {group.checkpoint.parent} hold the runs of group {group.name} "
            f"at different iterations ({', '.join(map(str, sorted(at)))}, or none): resume "
            "with the executor that made them"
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
