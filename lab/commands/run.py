"""`lab run`: Algorithm 1 with one bandit, streamed to a Rerun recording, and a summary.

    lab run [--bandit hoo] [--param v1=0.5 rho=0.5] [--preset paper] [--skills shipped]
            [--seed 0] [--iterations 1000] [--out FILE.rrd] [--connect [URL] | --spawn | --serve]

The bandit's parameters are those its class declares (`bandits.defaults`), given as
`--param NAME=VALUE`; the preset is the bandit's (paper, or paper-contextual for a contextual
bandit) unless `--preset` names one (`lab.loop.preferences`; docs/presets.md), or `--values`
and `--step-cost` make a custom one. The recording streams live to a viewer as it is
written with --connect, --spawn or --serve (`lab.record.live`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import bandits
from lab.commands.agent import TASKS, AgentSettings
from lab.commands.outputs import check_new, writing
from lab.commands.settings import (
    MAX_ITERATIONS,
    MAX_SEED,
    MAX_THREADS,
    THREADS,
    command_line,
)
from lab.loop.preferences import Preference, custom_preset, preset_for, preset_text
from lab.loop.specs import (
    RunSpec,
    params_text,
    parse_params,
    settable,
    value_text,
    vector_text,
)
from lab.record.live import LIVE_FIELDS, Live, LiveSettings


@dataclass(frozen=True)
class RunSettings(LiveSettings, AgentSettings):
    """Settings of `lab run`."""

    bandit: str = field(default="hoo", metadata={"choices": bandits.NAMES})
    """the bandit algorithm"""
    param: tuple[str, ...] = field(default=(), metadata={"metavar": "NAME=VALUE"})
    """the bandit's parameters (below: each bandit's, with its defaults)"""
    iterations: int = field(default=1000, metadata={"range": (1, MAX_ITERATIONS)})
    """iterations of Algorithm 1 (episodes)"""
    seed: int = field(default=0, metadata={"range": (0, MAX_SEED)})
    """seed of the bandit, the layouts, the contexts and the hidden preference function"""
    preset: str = field(default="", metadata={"metavar": "PRESET"})
    """the preferences: paper, paper-contextual[:d=D], unequal:dv=DV, contextual-positive[:d=D]
    or custom:OBJECT=V,...[,step_cost=C] (default: the bandit's, paper or paper-contextual)"""
    values: str = field(default="", metadata={"metavar": "OBJECT=V,..."})
    """any preference over the six objects (the others worth -1): a custom preset"""
    step_cost: float | None = field(default=None, metadata={"range": (0.0, 100.0)})
    """the custom preset's cost of a step (default 0.1)"""
    out: str = ""
    """the recording's path (default: recordings/<run name>.rrd)"""
    force: bool = False
    """overwrite the recording if it exists"""
    frames_every: int = field(default=1, metadata={"range": (0, MAX_ITERATIONS)})
    """record frames and value maps of every k-th episode (0: none)"""
    threads: int = field(default=THREADS, metadata={"range": (1, MAX_THREADS)})
    """torch threads (1 is robust on a busy machine)"""
    progress: bool = True
    """show a progress bar"""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.check_live()
        if (self.values or self.step_cost is not None) and self.preset:
            raise ValueError(
                f"--values and --step-cost make a custom preset: drop --preset {self.preset}"
            )
        contextual = Preference(self.preference(), self.seed).contextual
        if contextual != (self.bandit in bandits.CONTEXTUAL):
            needs = "context-free" if contextual else "contextual"
            raise ValueError(
                f"--bandit {self.bandit} needs a {needs} preset such as --preset "
                f"{preset_for(self.bandit)} (only contextual bandits see x), got "
                f"{self.preference()}"
            )
        bandits.make(self.bandit, seed=self.seed, **self.params())  # refuses bad values now

    def params(self) -> dict:
        try:
            return parse_params(self.bandit, ", ".join(self.param))
        except ValueError as error:
            raise ValueError(f"--param: {error}") from None

    @property
    def path(self) -> Path:
        """Where the recording goes."""
        if self.out:
            return Path(self.out)
        tasks = "" if self.task_names() == TASKS else "-" + "+".join(self.task_names())
        return Path("recordings") / f"{self.spec().name}{tasks}.rrd"

    def preference(self) -> str:
        """The preset's canonical text (`lab.loop.preferences`)."""
        if self.values or self.step_cost is not None:
            return custom_preset(self.values, self.step_cost)
        return preset_text(self.preset or preset_for(self.bandit))

    def spec(self) -> RunSpec:
        return RunSpec(self.bandit, self.params(), self.seed, self.preference())


def epilog() -> str:
    """Each bandit's parameters and their defaults, for `lab run --help`."""
    lines = ["bandit parameters (--param NAME=VALUE), with their defaults:"]
    for name in bandits.NAMES:
        params = (f"{k}={value_text(v)}" for k, v in settable(name).items())
        lines.append(f"  {name:9} {', '.join(params)}")
    return "\n".join(lines)


def main(settings: RunSettings) -> None:
    """Run Algorithm 1 with one bandit; write recordings/<name>.rrd and print a summary; with
    --serve, serve it until Ctrl-C."""
    with Live(settings) as live:
        stopped = run(settings, live)
        if not stopped:
            live.hold()
    if stopped:
        raise SystemExit(130)


def run(settings: RunSettings, live: Live) -> bool:
    """The run and its summary; whether Ctrl-C stopped it."""
    # Imported here, not above: `lab run --help` needs none of them (torch takes seconds).
    import numpy as np
    from tqdm import tqdm

    import skills
    from lab.loop.runs import Runs

    spec, path = settings.spec(), settings.path
    with writing(path), skills.use_threads(settings.threads):
        check_new(path, settings.force)
        live.start()
        source = settings.open_source()
        truth = settings.open_truth(source)
        every = settings.frames_every
        runs = Runs(
            [spec],
            source,
            truth,
            settings.max_steps,
            record_to=lambda s: path,
            frames=lambda t: every > 0 and t % every == 0,
            config={
                "iterations": settings.iterations,
                "command": command_line(
                    "run", settings, leave_out=("progress", "force", *LIVE_FIELDS)
                ),
            },
            stream_to=live.url,
        )
        bar = tqdm(range(settings.iterations), disable=not settings.progress, unit="it")
        stopped = False
        try:
            for _ in bar:
                runs.step_all()
                mean, w = np.mean(runs.rewards[0]), runs.last_weights[0, 0]
                bar.set_postfix(mean=f"{mean:.4f}", w=f"{w:.3f}", refresh=False)
        except KeyboardInterrupt:
            bar.close()
            print(f"\nstopped after {runs.t} iterations")
            stopped = True
        finally:
            runs.close()
    params = params_text(runs.bandits[0].params)
    print(f"{spec.bandit} ({params}), preset {spec.preset}, seed {spec.seed}: {runs.t} iterations")
    acting = (
        f"Boltzmann at tau {truth.policy_tau:g}" if truth.play.policy == "boltzmann" else "greedy"
    )
    print(f"  composed by {skills.RULE_NAMES[truth.play.rule]}, {acting}")
    oracle = runs.configs[0].get("oracle")
    if runs.t:
        result = runs.result(0)
        print(
            f"  mean reward {result.mean_reward:.4f}; final cumulative regret {result.regret:.2f}"
        )
    if runs.t and oracle and len(source.names) > 2:
        print(
            f"  skills {', '.join(source.names)}: best-weight estimate "
            f"{vector_text(runs.bandits[0].best_weight())}; mean chosen w "
            f"{vector_text(runs.weight_sums[:, 0] / runs.t)}\n  the oracle's best w* = "
            f"{vector_text(oracle['best_weights'])}, the centre of the {len(oracle['tied'])} "
            f"weights of the 0.1 simplex grid within a standard error of the best; expected "
            f"return {oracle['best_mean_reward']:.4f} ± {oracle['best_standard_error']:.4f}"
        )
    elif runs.t and oracle:
        low, high = oracle["best_interval"]
        estimator = (
            "end of the most-played path" if spec.bandit in ("hoo", "zooming") else "best arm"
        )
        print(
            f"  best-weight estimate w = {result.estimate:.3f} ({estimator}); mean chosen w = "
            f"{result.mean_weight:.3f}\n  the oracle's best w* = {oracle['best_weight']:.2f}, the "
            f"middle of the weights within a standard error of the best, [{low:.2f}, {high:.2f}]; "
            f"expected return {oracle['best_mean_reward']:.4f} "
            f"± {oracle['best_standard_error']:.4f}"
        )
    print(f"  recording: {path}\n  view it:   lab replay {path}")
    return stopped
