"""`lab sweep`: the paper's experiments, Table 1's grid x seeds, with every run advanced together.

    lab sweep [--preset paper|PRESET] [--algorithms ucb hoo ...] [--iterations N] [--seeds 0 43 ...]
              [--skills shipped|oracle|DIR] [--workers K] [--executor local|ray] [--address ADDR]
              [--out DIR] [--connect [URL] | --spawn | --serve]

The runs are `lab.loop.paper`'s, their groups `lab.loop.sweep`'s. OUT (default
recordings/sweep-<preset>-<skills>) holds:

    sweep.json               the settings; a sweep resumed in OUT must have the same results
                             settings (the executor, its workers, its address and the
                             progress bar may change)
    runs/<run>.rrd           one recording per run (frames and value maps every k-th episode)
    checkpoints/<group>.json each group's state, every --checkpoint-every iterations (the local
                             executor's groups: `all`, or `part1of2`, ... with several
                             workers): a stopped or killed sweep resumes from there, and ends
                             with the same results as one never stopped
    results.json, results.md the results table (`lab.report.table`): each setting's final mean
                             reward, cumulative regret against the oracle's best weight and
                             best-weight estimate, mean ± std across seeds (ddof 0)

`lab report OUT` turns the recordings into the paper's figures. With --connect, --spawn or
--serve every run's recording streams live to one viewer as well, at each checkpoint
(`lab.record.live`).
"""

from __future__ import annotations

import importlib.util
import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from lab import write_atomically
from lab.commands.agent import TASKS, AgentSettings
from lab.commands.outputs import writing
from lab.commands.settings import (
    MAX_ITERATIONS,
    MAX_SEED,
    MAX_THREADS,
    THREADS,
    usable_cores,
)
from lab.loop.paper import PAPER_SEEDS, TABLE_1, bandits_for, table_1_specs
from lab.loop.preferences import Preference
from lab.record.live import LIVE_FIELDS, Live, LiveSettings

NOT_RESULTS = ("executor", "workers", "address", "progress", "out", *LIVE_FIELDS)
"""Settings that do not change a sweep's results: a resumed sweep may change them."""
RAY_INSTALL = "pip install -c constraints.txt -e '.[ray]'"
WORKERS = usable_cores()
MAX_WORKERS = 256


@dataclass(frozen=True)
class SweepSettings(LiveSettings, AgentSettings):
    """Settings of `lab sweep`."""

    preset: str = "paper"
    """the experiment: paper (Table 1; contextual bandits on the paper-contextual preset), or any
    preset (unequal:dv=0.25, contextual-positive:d=5, ...; see docs/presets.md), played by the
    bandits named that can play it"""
    algorithms: tuple[str, ...] = field(
        default=tuple(TABLE_1), metadata={"choices": tuple(TABLE_1)}
    )
    """the bandits to sweep, each over its Table 1 settings"""
    settings: int = field(default=5, metadata={"range": (1, 5)})
    """how many of each bandit's five Table 1 settings to sweep (the first k, as Table 1 lists)"""
    iterations: int = field(default=1000, metadata={"range": (1, MAX_ITERATIONS)})
    """iterations of Algorithm 1 in every run"""
    seeds: tuple[int, ...] = PAPER_SEEDS
    """the seeds every setting runs with"""
    out: str = ""
    """the sweep's directory (default: recordings/sweep-<preset>-<skills>)"""
    frames_every: int = field(default=100, metadata={"range": (0, MAX_ITERATIONS)})
    """record frames and value maps of every k-th episode of each run (0: none)"""
    checkpoint_every: int = field(default=100, metadata={"range": (1, MAX_ITERATIONS)})
    """iterations between two checkpoints"""
    executor: Literal["local", "ray"] = "local"
    """local: the runs split over --workers processes on this machine; ray: a Ray task per
    algorithm"""
    workers: int = field(default=WORKERS, metadata={"range": (1, MAX_WORKERS)})
    """the local executor's worker processes, each advancing its share of the runs; 1: every
    run in this process (the default is the cores this process may use)"""
    address: str = ""
    """the Ray cluster to join (default: start a local Ray instance)"""
    threads: int = field(default=THREADS, metadata={"range": (1, MAX_THREADS)})
    """torch threads of each group (each worker process)"""
    progress: bool = True
    """show a progress bar"""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.check_live()
        unknown = [name for name in self.algorithms if name not in TABLE_1]
        if unknown or not self.algorithms:
            raise ValueError(
                f"--algorithms must name some of {', '.join(TABLE_1)}; got {' '.join(unknown)}"
            )
        if len(set(self.algorithms)) != len(self.algorithms):
            raise ValueError(f"--algorithms names a bandit twice: {' '.join(self.algorithms)}")
        if self.preset != "paper":
            object.__setattr__(self, "preset", Preference(self.preset, 0).text)
            playing = bandits_for(self.preset, self.algorithms)
            if not playing:
                kind = "contextual" if Preference(self.preset, 0).contextual else "context-free"
                raise ValueError(
                    f"--preset {self.preset} is {kind}, and none of --algorithms "
                    f"{' '.join(self.algorithms)} plays it"
                )
            object.__setattr__(self, "algorithms", playing)
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"--seeds must be distinct, got {' '.join(map(str, self.seeds))}")
        bad = [seed for seed in self.seeds if not 0 <= seed <= MAX_SEED]
        if bad:
            raise ValueError(f"--seeds must be whole numbers in 0..{MAX_SEED}, got {bad[0]}")
        if self.address and self.executor != "ray":
            raise ValueError(f"--address {self.address} needs --executor ray")
        if self.executor == "ray" and importlib.util.find_spec("ray") is None:
            raise ValueError(f"--executor ray needs Ray, which is not installed: {RAY_INSTALL}")

    @property
    def directory(self) -> Path:
        name = Path(self.skills).name if Path(self.skills).is_dir() else self.skills
        play = ["+".join(self.task_names())] if self.task_names() != TASKS else []
        play += [f"tau{self.tau:g}"] if self.tau is not None else []
        play += [self.compose] if self.compose != "eq9" else []
        play += [self.policy] if self.policy != "greedy" else []
        play += [f"ptau{self.policy_tau:g}"] if self.policy_tau is not None else []
        preset = re.sub(r"[^A-Za-z0-9.+]+", "-", self.preset)
        default = Path("recordings") / "-".join(["sweep", preset, name, *play])
        return Path(self.out) if self.out else default

    def results_settings(self) -> dict[str, Any]:
        """The settings that make a sweep's results; resuming needs the same ones."""
        return {k: v for k, v in asdict(self).items() if k not in NOT_RESULTS}


def check_directory(settings: SweepSettings, versions: dict[str, str]) -> None:
    """Start OUT afresh, or check it holds this same sweep (to resume it)."""
    out = settings.directory
    saved = out / "sweep.json"
    config = json.loads(json.dumps(settings.results_settings()))  # tuples as JSON has them
    if saved.exists():
        before = json.loads(saved.read_text())["settings"]
        before = {k: v for k, v in before.items() if k not in NOT_RESULTS}
        changed = sorted(k for k in set(before) | set(config) if before.get(k) != config.get(k))
        if changed:
            raise ValueError(
                f"{out} holds a sweep with other settings ({', '.join(changed)}); "
                "resume it with the same settings, or choose another --out"
            )
        return
    if out.exists() and any(out.iterdir()):
        raise ValueError(f"{out} exists and holds no sweep; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    write_atomically(saved, json.dumps({"settings": config, "versions": versions}, indent=2))


def main(settings: SweepSettings) -> None:
    """Run the paper's grid (Table 1) x seeds, batched; resumes an interrupted sweep."""
    # Imported here, not above: `lab sweep --help` needs no torch.
    import lab
    from lab.loop.executors import execute
    from lab.loop.sweep import groups

    out = settings.directory
    if settings.address:  # a cluster that is not there is refused before anything is written
        from lab.loop.ray_executor import check_address

        check_address(settings.address)
    with writing(out), Live(settings) as live:
        check_directory(settings, lab.versions())
        live.start()
        specs = table_1_specs(
            settings.algorithms, settings.settings, settings.seeds, settings.preset
        )
        print(f"sweep of {len(specs)} runs x {settings.iterations} iterations into {out}/")
        jobs = groups(
            specs, settings.executor, out, settings, settings.results_settings(), settings.workers
        )
        try:
            done = execute(jobs, settings.executor, settings.address, settings.progress)
        except KeyboardInterrupt:
            print(
                f"\nstopped; the same command resumes from the last checkpoint in {out}/checkpoints"
            )
            raise SystemExit(130) from None
        by_name = {result.name: result for result in done}
        write_results(settings, [by_name[spec.name] for spec in specs])
        live.hold()


def write_results(settings: SweepSettings, results: list) -> None:
    """results.json and results.md, written whole or not at all; the table printed."""
    from lab.report.table import WEIGHTS_NOTE, markdown_table, settings_of
    from skills import RULE_NAMES

    out = settings.directory
    rows = [s.as_json() for s in settings_of(results)]
    runs = [r.as_json() for r in results]
    write_atomically(out / "results.json", json.dumps({"runs": runs, "settings": rows}, indent=2))
    table = settings_of(results, paper=True)
    seeds = ", ".join(map(str, settings.seeds))
    play = "" if settings.compose == "eq9" else f", composed by {RULE_NAMES[settings.compose]}"
    play += f", {settings.policy}" if settings.policy != "greedy" else ""
    lines = [
        f"# Sweep: preset {settings.preset}, skills {settings.skills}{play}",
        "",
        f"{len(table)} settings x seeds {seeds}, {settings.iterations} iterations each. Values "
        f"are mean ± std across seeds (ddof 0) of each run's last iteration. {WEIGHTS_NOTE}",
        "",
        *markdown_table(table),
    ]
    text = "\n".join(lines) + "\n"
    write_atomically(out / "results.md", text)
    print(text)
    print(f"results: {out / 'results.md'}\nfigures: lab report {out} --out {out / 'report'}")
