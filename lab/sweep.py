"""`lab sweep`: the paper's experiments, Table 1's grid x seeds, with every run advanced together.

    lab sweep --preset paper [--algorithms ucb hoo ...] [--iterations N] [--seeds 0 43 ...]
              [--skills shipped|oracle|DIR] [--executor local|ray] [--address ADDR] [--out DIR]

Table 1 gives each bandit five parameter settings; each runs Algorithm 1 (`lab.run`) once per
seed. Context-free bandits play the `paper` preset, contextual ones `paper-contextual`. The runs
are split into groups; each group is one `lab.run.Runs`, so one batched env step and one forward
pass per skill serve all its runs. The local executor runs one group of every run; the Ray
executor runs one group per algorithm as a Ray task. A run's results do not depend on its group,
so both give the same table.

OUT (default recordings/sweep-<preset>-<skills>) holds:

    sweep.json               the settings; a sweep resumed in OUT must have the same ones
    runs/<run>.rrd           one recording per run (frames and value maps every k-th episode)
    checkpoints/<group>.json each group's state (`Runs.state_dict`), every --checkpoint-every
                             iterations: a stopped or killed sweep resumes from there, and ends
                             with the same results as one never stopped
    results.json, results.md each setting's final mean reward, cumulative regret against the
                             oracle's best weight and best-weight estimate, mean ± std across
                             seeds (ddof 0)

`lab report OUT` turns the recordings into the paper's figures.
"""

from __future__ import annotations

import json
import math
import os
from collections import defaultdict
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
from tqdm import tqdm

import bandits
import skills
from lab.run import Runs, RunSpec, load_source, versions
from lab.truth import Truth
from skills.threads import DEFAULT_THREADS

SQRT2, SQRT3 = math.sqrt(2.0), math.sqrt(3.0)
TABLE_1: dict[str, list[dict[str, float]]] = {
    "ucb": [{"alpha": a} for a in (0.0, 1.0, SQRT2, SQRT3, 2.0)],
    "softmax": [{"tau": t} for t in (0.1, 0.2, 0.3, 0.4, 0.5)],
    "exp3": [{"gamma": g} for g in (0.1, 0.2, 0.3, 0.4, 0.5)],
    "thompson": [{"mu0": m} for m in (0.1, 0.2, 0.3, 0.4, 0.5)],
    "zooming": [{"alpha": a} for a in (0.0, 1.0, SQRT2, SQRT3, 2.0)],
    "hoo": [
        {"v1": v1, "rho": rho}
        for v1, rho in ((0.2, 0.8), (0.4, 0.6), (0.5, 0.5), (0.7, 0.4), (0.9, 0.3))
    ],
    "linucb": [{"alpha": a} for a in (0.0, 1.0, SQRT2, SQRT3, 2.0)],
    "lints": [{"R": r} for r in (0.0, 0.01, 0.5, 1.0, SQRT2)],
}
"""The parameter settings of the paper's Table 1, five per bandit."""
PAPER_SEEDS = (0, 43, 51, 79, 101)
RESUMABLE = ("progress", "address", "out")
"""Settings a resumed sweep may change."""


@dataclass(frozen=True)
class SweepCommand:
    """Settings of `lab sweep`."""

    preset: Literal["paper"] = "paper"
    """the experiment: paper (Table 1; contextual bandits on the paper-contextual preset)"""
    algorithms: tuple[str, ...] = tuple(TABLE_1)
    """the bandits to sweep, each over its Table 1 settings"""
    settings: int = 5
    """how many of each bandit's five Table 1 settings to sweep (the first k, as Table 1 lists)"""
    iterations: int = 1000
    """iterations of Algorithm 1 in every run"""
    seeds: tuple[int, ...] = PAPER_SEEDS
    """the seeds every setting runs with"""
    skills: str = "shipped"
    """the skills: shipped (the learned DQN skills), oracle (their exact Q), or a directory"""
    out: str = ""
    """the sweep's directory (default: recordings/sweep-<preset>-<skills>)"""
    frames_every: int = 100
    """record frames and value maps of every k-th episode of each run (0: none)"""
    checkpoint_every: int = 100
    """iterations between two checkpoints"""
    executor: Literal["local", "ray"] = "local"
    """local: all runs in this process; ray: a Ray task per algorithm"""
    address: str = ""
    """the Ray cluster to join (default: start a local Ray instance)"""
    max_steps: int = 1000
    """step limit of an episode"""
    truth_layouts: int = 1000
    """fixed random layouts behind the oracle's expected returns"""
    threads: int = DEFAULT_THREADS
    """torch threads of each group"""
    progress: bool = True
    """show a progress bar"""

    def __post_init__(self) -> None:
        unknown = [name for name in self.algorithms if name not in TABLE_1]
        if unknown or not self.algorithms:
            raise ValueError(
                f"--algorithms must name some of {', '.join(TABLE_1)}; got {' '.join(unknown)}"
            )
        if len(set(self.algorithms)) != len(self.algorithms):
            raise ValueError(f"--algorithms names a bandit twice: {' '.join(self.algorithms)}")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"--seeds must be distinct, got {' '.join(map(str, self.seeds))}")
        if not 1 <= self.settings <= 5:
            raise ValueError(f"--settings must be in 1..5 (Table 1 has five), got {self.settings}")
        for name in ("iterations", "checkpoint_every", "threads", "truth_layouts", "max_steps"):
            if getattr(self, name) < 1:
                raise ValueError(
                    f"--{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}"
                )
        if self.frames_every < 0:
            raise ValueError(f"--frames-every must be >= 0, got {self.frames_every}")
        if self.address and self.executor != "ray":
            raise ValueError(f"--address {self.address} needs --executor ray")

    @property
    def directory(self) -> Path:
        name = Path(self.skills).name if Path(self.skills).is_dir() else self.skills
        return Path(self.out) if self.out else Path("recordings") / f"sweep-{self.preset}-{name}"

    def specs(self) -> list[RunSpec]:
        """Every run of the sweep, algorithm by algorithm, setting by setting, seed by seed."""
        return [
            RunSpec(name, params, seed, preset_of(name))
            for name in self.algorithms
            for params in TABLE_1[name][: self.settings]
            for seed in self.seeds
        ]


def preset_of(bandit: str) -> str:
    return "paper-contextual" if bandit in bandits.CONTEXTUAL else "paper"


@dataclass(frozen=True)
class Group:
    """Runs advanced together, by one process; the unit of work of an executor."""

    name: str
    specs: tuple[RunSpec, ...]
    directory: Path
    command: SweepCommand = field(repr=False)

    @property
    def checkpoint(self) -> Path:
        return self.directory / "checkpoints" / f"{self.name}.json"


def groups(command: SweepCommand) -> list[Group]:
    """Local: one group of every run. Ray: a group per algorithm."""
    specs, out = command.specs(), command.directory
    if command.executor == "local":
        return [Group("all", tuple(specs), out, command)]
    return [
        Group(name, tuple(s for s in specs if s.bandit == name), out, command)
        for name in command.algorithms
    ]


def run_group(group: Group) -> list[dict[str, Any]]:
    """Run (or resume) a group to the end; each run's final results."""
    command = group.command
    state = json.loads(group.checkpoint.read_text()) if group.checkpoint.exists() else None
    with skills.use_threads(command.threads):
        source = load_source(command.skills)
        truth = Truth(source, command.truth_layouts, command.max_steps)
        every = command.frames_every
        runs = Runs(
            list(group.specs),
            source,
            truth,
            command.max_steps,
            record_to=lambda spec: group.directory / "runs" / f"{spec.name}.rrd",
            frames=lambda t: every > 0 and t % every == 0,
            config={"iterations": command.iterations, "sweep": sweep_config(command)},
            state=state,
            batched=True,
        )
        bar = tqdm(
            total=command.iterations,
            initial=runs.t,
            disable=not command.progress,
            unit="it",
            desc=f"{group.name} ({len(group.specs)} runs)",
        )
        try:
            while runs.t < command.iterations:
                runs.step_all()
                bar.update()
                if runs.t % command.checkpoint_every == 0 or runs.t == command.iterations:
                    runs.flush()  # the recordings hold everything the checkpoint does
                    save_checkpoint(group.checkpoint, runs.state_dict())
        finally:
            bar.close()
            runs.close()
    return [
        {
            "name": spec.name,
            "bandit": spec.bandit,
            "params": spec.params,
            "seed": spec.seed,
            "preset": spec.preset,
            "iterations": runs.t,
            "mean_reward": float(np.mean(runs.rewards[i])),
            "regret": float(runs.regret[i]),
            "estimate": estimate(runs, i),
            "best_weight": runs.configs[i].get("oracle", {}).get("best_weight"),
        }
        for i, spec in enumerate(runs.specs)
    ]


def estimate(runs: Runs, i: int) -> float | None:
    """A context-free run's best-weight estimate of the first skill (None for contextual)."""
    if runs.preferences[i].contextual:
        return None
    return float(runs.bandits[i].best_weight(None)[0])


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    """Write atomically: a kill mid-write leaves the previous checkpoint whole."""
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".partial")
    partial.write_text(json.dumps(state))
    os.replace(partial, path)


def sweep_config(command: SweepCommand) -> dict[str, Any]:
    """The settings that make a sweep; resuming needs the same ones."""
    return {k: v for k, v in asdict(command).items() if k not in RESUMABLE}


def check_directory(command: SweepCommand) -> None:
    """Start OUT afresh, or check it holds this same sweep (to resume it)."""
    out = command.directory
    saved = out / "sweep.json"
    config = json.loads(json.dumps(sweep_config(command)))  # tuples as JSON has them
    if saved.exists():
        before = json.loads(saved.read_text())["settings"]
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
    saved.write_text(json.dumps({"settings": config, "versions": versions()}, indent=2))


def execute(command: SweepCommand) -> list[dict[str, Any]]:
    """Every group run to the end by the executor; every run's results, in sweep order."""
    jobs = groups(command)
    if command.executor == "local":
        return [result for job in jobs for result in run_group(job)]
    import ray

    ray.init(address=command.address or None, include_dashboard=False, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=1)(run_group)
        quiet = replace(command, progress=False)
        remote = [Group(j.name, j.specs, j.directory.absolute(), quiet) for j in jobs]
        return [
            result for results in ray.get([task.remote(j) for j in remote]) for result in results
        ]
    finally:
        ray.shutdown()


def table(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per setting: the mean and std across seeds of each run's final values."""
    settings: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for result in results:
        key = (result["preset"], result["bandit"], json.dumps(result["params"], sort_keys=True))
        settings[key].append(result)
    rows = []
    for (preset, bandit, _), runs in settings.items():
        row: dict[str, Any] = {
            "preset": preset,
            "bandit": bandit,
            "params": runs[0]["params"],
            "seeds": [run["seed"] for run in runs],
            "iterations": runs[0]["iterations"],
        }
        for key in ("mean_reward", "regret", "estimate"):
            values = [run[key] for run in runs if run[key] is not None]
            row[key] = [float(np.mean(values)), float(np.std(values))] if values else None
        row["best_weight"] = runs[0]["best_weight"]
        rows.append(row)
    return rows


def markdown(rows: list[dict[str, Any]], command: SweepCommand) -> str:
    """results.md: the table, and each bandit's best setting by final mean reward."""

    def cell(value: list[float] | None, digits: int = 4) -> str:
        return "—" if value is None else f"{value[0]:.{digits}f} ± {value[1]:.{digits}f}"

    lines = [
        f"# Sweep: preset {command.preset}, skills {command.skills}",
        "",
        f"{len(rows)} settings x seeds {', '.join(map(str, command.seeds))}, "
        f"{command.iterations} iterations each. Values are mean ± std across seeds (ddof 0) of "
        "each run's final running mean reward, cumulative regret against the oracle's best "
        "weight, and best-weight estimate w (context-free bandits).",
        "",
        "| preset | bandit | params | mean reward | regret | best-w estimate | oracle best w |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        params = ", ".join(f"{k}={v:.4g}" for k, v in row["params"].items())
        best = "—" if row["best_weight"] is None else f"{row['best_weight']:.2f}"
        lines.append(
            f"| {row['preset']} | {row['bandit']} | {params} | {cell(row['mean_reward'])} | "
            f"{cell(row['regret'], 2)} | {cell(row['estimate'], 3)} | {best} |"
        )
    lines += ["", "Best setting of each bandit (highest mean reward):", ""]
    by_bandit: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        by_bandit[row["bandit"]].append(row)
    for bandit, settings in by_bandit.items():
        best = max(settings, key=lambda r: r["mean_reward"][0])
        params = ", ".join(f"{k}={v:.4g}" for k, v in best["params"].items())
        lines.append(f"- {bandit}: {params}, mean reward {cell(best['mean_reward'])}")
    return "\n".join(lines) + "\n"


def sweep(command: SweepCommand) -> None:
    """Run the paper's grid (Table 1) x seeds, batched; resumes an interrupted sweep."""
    check_directory(command)
    out = command.directory
    runs = len(command.specs())
    print(f"sweep of {runs} runs x {command.iterations} iterations into {out}/")
    try:
        results = execute(command)
    except KeyboardInterrupt:
        print(f"\nstopped; the same command resumes from the last checkpoint in {out}/checkpoints")
        raise SystemExit(130) from None
    rows = table(results)
    (out / "results.json").write_text(json.dumps({"runs": results, "settings": rows}, indent=2))
    text = markdown(rows, command)
    (out / "results.md").write_text(text)
    print(text)
    print(f"results: {out / 'results.md'}\nfigures: lab report {out} --out {out / 'report'}")
