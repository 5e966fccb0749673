"""`lab gui`: the live web GUI (viser), where a person composes the skills by hand and watches.

    lab gui [--host 127.0.0.1] [--port 8080] [--skills shipped|oracle|DIR] [--record FILE.rrd]

The page (`lab.gui_page`) shows: the skills composed; a weight slider per skill (normalised to
the simplex, two skills read as one w, the first skill's) and tau; the preference (object values
and step cost) with the exact oracle's mu(w) and best weight w*; a context x (drawn, a preset or
its leading coordinates edited) with a contextual bandit's weight for it beside the oracle's
w*(x); the composed agent playing live, greedy on Eq. 9,

    Q_w(s, a) = tau * log( sum_i w_i * exp(Q_i(s, a) / tau) ),

with the frame, the value maps, a 3-D board; and bandit mode: Algorithm 1 (`lab.run.Runs`)
started from the page, its w_t, R_t, running mean and HOO tree growing live, recorded with
`--record` through `lab.recording.RunRecording`.

Threads: viser's callbacks only leave the newest value asked for under a key in a `Mailbox`
(latest wins, no queue); one loop thread takes them, applies them to the `Session` (the state
machine, plain Python, usable without a browser) and pushes what changed to the page. A bandit
run advances in a worker thread of its own (`BanditRun`), and skills load in another, so
neither stalls the live view. Ctrl-C stops the server, the run and its recording cleanly.
"""

from __future__ import annotations

import ipaddress
import json
import re
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

import bandits
import skills
from lab.collect_env import check_max_steps
from lab.collect_vector_env import CollectVectorEnv
from lab.game import OBJECTS, check_layout, random_layout
from lab.preferences import CONTEXT_DIM, CONTEXT_HIGH, Preference
from lab.run import BANDIT_PARAMETERS, Runs, RunSpec, load_source
from lab.truth import GRID, SkillSource, Truth
from skills.threads import DEFAULT_THREADS

PREFERENCE_PRESETS = ("paper", "paper-contextual", "custom")
CONTEXT_PRESETS = {
    "middle: all 2.5": CONTEXT_HIGH / 2,
    "low: all 0": 0.0,
    "high: all 5": CONTEXT_HIGH,
}
LEADING = 5
"""How many leading coordinates of the context the page edits."""
AT_END = ("new layout", "same layout", "pause")
MAX_SPEED = 30
MAX_BOARD_RATE = 30
BOARD_RATE = 1
"""The 3-D board's updates/s while the agent plays, at first (0: only when paused)."""


@dataclass(frozen=True)
class GuiCommand:
    """Settings of `lab gui`."""

    host: str = "127.0.0.1"
    """address to serve on: loopback by default; any other address warns (the page has no login)"""
    port: int = 8080
    """port to serve on (if it is taken, viser takes the next free one; the printed URL is right)"""
    skills: str = "shipped"
    """the skills: shipped (the learned DQN skills), oracle (their exact Q), or a directory"""
    record: str = ""
    """write each bandit run started in the page to this .rrd (the second to FILE-2.rrd, ...)"""
    truth_layouts: int = 1000
    """fixed random layouts behind the oracle's mu(w) and w*"""
    max_steps: int = 1000
    """step limit of an episode"""
    seed: int = 0
    """seed of the layouts and contexts the page draws"""
    threads: int = DEFAULT_THREADS
    """torch threads"""

    def __post_init__(self) -> None:
        if not self.host:
            raise ValueError("--host must be an address to serve on, e.g. 127.0.0.1")
        if not 1 <= self.port <= 65535:
            raise ValueError(f"--port must be a port in 1..65535, got {self.port}")
        if self.record and Path(self.record).suffix != ".rrd":
            raise ValueError(f"--record must name an .rrd file, got {self.record!r}")
        if self.truth_layouts < 1:
            raise ValueError(f"--truth-layouts must be >= 1, got {self.truth_layouts}")
        if self.seed < 0:
            raise ValueError(f"--seed must be >= 0, got {self.seed}")
        check_max_steps(self.max_steps)


def is_loopback(host: str) -> bool:
    """Whether `host` names this machine only (127.0.0.0/8, ::1, localhost)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class Mailbox:
    """What the page asked for: the newest value under each key, taken all at once (no queue).

    A slider dragged through 50 values leaves only the last; `bump` counts presses instead,
    for a button whose every click counts (Step).
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._latest: dict[str, Any] = {}
        self._wake = threading.Event()

    def put(self, key: str, value: Any = True) -> None:
        with self._lock:
            self._latest.pop(key, None)  # re-inserted last: requests apply in the order made
            self._latest[key] = value
            self._wake.set()

    def bump(self, key: str) -> None:
        with self._lock:
            self._latest[key] = self._latest.get(key, 0) + 1
            self._wake.set()

    def take(self) -> dict[str, Any]:
        with self._lock:
            latest, self._latest = self._latest, {}
            self._wake.clear()
        return latest

    def wait(self, timeout: float) -> None:
        """Until something is put, or `timeout` seconds."""
        self._wake.wait(max(timeout, 0.0))


def load_skills(spec: str, truth_layouts: int, max_steps: int) -> tuple[SkillSource, Truth]:
    """The skills (`lab.run.load_source`) and the truth about them, its mu cache warmed."""
    source = load_source(spec)
    truth = Truth(source, truth_layouts, max_steps)
    truth.curve(Preference("paper", 0).values(), Preference("paper", 0).step_cost)
    return source, truth


def checkpointed_bandit(checkpoint: dict[str, Any], file: str, name: str) -> dict[str, Any]:
    """The bandit state of run `name` (or of the first contextual run) in a sweep's checkpoint."""
    runs = {run["name"]: run["bandit"] for run in checkpoint["runs"]}
    if name:
        if name not in runs:
            raise ValueError(f"{file} has no run {name!r}; it has {', '.join(runs)}")
        return runs[name]
    contextual = [state for state in runs.values() if state.get("name") in bandits.CONTEXTUAL]
    if not contextual:
        raise ValueError(f"{file} holds no contextual run ({', '.join(bandits.CONTEXTUAL)})")
    return contextual[0]


def parse_numbers(text: str, what: str, count: range, low: float, high: float) -> list[float]:
    """Numbers separated by commas or spaces, `len` in `count`, each finite in [low, high]."""
    try:
        numbers = [float(part) for part in re.split(r"[,\s]+", text.strip()) if part]
    except ValueError:
        numbers = []
    if len(numbers) not in count or not all(low <= v <= high for v in numbers):
        size = f"{count.start} to {count.stop - 1}" if len(count) > 1 else str(count.start)
        raise ValueError(
            f"{what} takes {size} numbers in [{low:g}, {high:g}] separated by commas; got {text!r}"
        )
    return numbers


def parse_params(bandit: str, text: str) -> dict[str, float]:
    """Bandit parameters written `name=value, ...`, checked against what `bandit` takes."""
    takes = [p for p in bandits.defaults(bandit) if p in BANDIT_PARAMETERS]
    params = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, _, value = (part.strip() for part in item.partition("="))
        if name not in takes:
            allowed = ", ".join(takes) or "none"
            raise ValueError(f"{bandit} takes no parameter {name!r}; its parameters: {allowed}")
        try:
            params[name] = float(value)
        except ValueError:
            raise ValueError(f"parameter {name} must be a number, got {value!r}") from None
    return params


@dataclass(frozen=True, eq=False)
class RunView:
    """A bandit run as of its last iteration: a snapshot the worker swaps in whole (two views
    are the same only if they are one object)."""

    t: int
    weights: np.ndarray
    rewards: np.ndarray
    regret: float
    estimate: float | None
    info: dict[str, np.ndarray]
    choice: tuple[np.ndarray, np.ndarray] | None
    """(the context it was asked about, the contextual bandit's weight for it)"""


class BanditRun:
    """One run of Algorithm 1 (`lab.run.Runs`), advanced by a worker thread: pause, resume, stop."""

    def __init__(
        self,
        spec: RunSpec,
        source: SkillSource,
        truth: Truth,
        iterations: int,
        max_steps: int,
        record: Path | None,
    ) -> None:
        self.spec, self.iterations, self.record = spec, iterations, record
        config = {"iterations": iterations, "command": "lab gui"}
        self.runs = Runs(
            [spec], source, truth, max_steps, record_to=lambda s: record, config=config
        )
        self.bandit = self.runs.bandits[0]
        self.lock = threading.Lock()
        self.context: np.ndarray | None = None
        self.view = self._view([])
        self.error = ""
        self._go, self._stop = threading.Event(), threading.Event()
        self._go.set()
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._work, name="bandit-run", daemon=True)
        self._thread.start()

    @property
    def state(self) -> str:
        if self._done.is_set():
            return "stopped" if self.view.t < self.iterations else "finished"
        return "running" if self._go.is_set() else "paused"

    def pause(self) -> None:
        self._go.clear()

    def resume(self) -> None:
        self._go.set()

    def stop(self) -> None:
        """End the run after its current iteration and close its recording."""
        self._stop.set()
        self._go.set()
        self._thread.join()

    def choose(self, context: np.ndarray) -> np.ndarray | None:
        """The contextual bandit's weight for `context` now, or None while an iteration runs
        (the worker answers after it, in `view.choice`)."""
        self.context = context
        if not self.lock.acquire(blocking=False):
            return None
        try:
            return self.bandit.best_weight(context)
        finally:
            self.lock.release()

    def _work(self) -> None:
        weights: list[float] = []
        try:
            while not self._stop.is_set() and self.runs.t < self.iterations:
                if not self._go.wait(0.1) or self._stop.is_set():
                    continue
                with self.lock:
                    self.runs.step_all()
                    weights.append(float(self.runs.last_weights[0, 0]))
                    self.view = self._view(weights)
        except Exception as error:  # shown in the page; the run ends, the GUI goes on
            self.error = f"the bandit run failed at iteration {self.runs.t}: {error!r}"
        finally:
            with self.lock:
                self.runs.close()
            self._done.set()

    def _view(self, weights: list[float]) -> RunView:
        contextual = self.bandit.takes_context
        x = self.context
        return RunView(
            t=self.runs.t,
            weights=np.array(weights),
            rewards=np.array(self.runs.rewards[0]),
            regret=float(self.runs.regret[0]),
            estimate=None if contextual else float(self.bandit.best_weight()[0]),
            info={} if contextual and x is None else self.bandit.info(x if contextual else None),
            choice=(x, self.bandit.best_weight(x)) if contextual and x is not None else None,
        )


class Session:
    """Everything the page shows and changes, advanced by one loop thread; no browser needed.

    Callers apply requests (`apply`, as the page's `Mailbox` holds them), let time pass (`tick`)
    and read the attributes; `changed` names the parts that changed since it was last cleared:
    skills, weights, curve, context, layout, frame, maps, status, bandit, messages, and the
    controls whose values the session set itself: sliders (weights and tau), prefs (preset,
    values, step cost), preset (the preset alone), context_controls (seed, leading
    coordinates). A person's accepted edit is never echoed back into its control (while a
    slider is dragged, the echo would be older than the slider); a refused weight snaps back.
    """

    def __init__(
        self,
        skills_spec: str = "shipped",
        truth_layouts: int = 1000,
        max_steps: int = 1000,
        seed: int = 0,
        record: str | Path = "",
    ) -> None:
        self.truth_layouts, self.max_steps = truth_layouts, check_max_steps(max_steps)
        self.record = Path(record) if record else None
        self.rng = np.random.default_rng(seed)
        self.changed: set[str] = set()
        self.messages: dict[str, str] = {}
        self.skills_spec = skills_spec
        self.source, self.truth = load_skills(skills_spec, truth_layouts, max_steps)
        self._loading: tuple[str, Future] | None = None
        self._loader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="load-skills")
        self.raw_weights = np.full(len(self.source.names), 1.0)
        self.tau = self.source.tau
        self.preset, self.pref_seed = "paper", 0
        self.values, self.step_cost = (
            Preference("paper", 0).values(),
            Preference("paper", 0).step_cost,
        )
        self.context = Preference("paper-contextual", 0).context(self.rng)
        self.run: BanditRun | None = None
        self.runs_started = 0
        self.loaded: bandits.Bandit | None = None
        self.context_bandit = ""  # "run" or "loaded": which bandit answers for the context
        self.bandit_weight: np.ndarray | None = None
        self.env = CollectVectorEnv(1, max_steps=max_steps, autoreset_mode=AutoresetMode.DISABLED)
        self.playing, self.speed, self.at_end = False, 10.0, AT_END[0]
        self.board_rate = float(BOARD_RATE)
        self.last_episode = ""
        self.episodes = 0
        self._seen_view: RunView | None = None
        self._handlers = self._request_handlers()
        self._curve()
        self._start(random_layout(self.rng))
        self._context_changed()

    # -- requests --------------------------------------------------------------------------

    def apply(self, requests: dict[str, Any]) -> None:
        """Apply what the page asked for, in order; a refused request leaves a message for its
        section, a good one clears it (or leaves the line it returns)."""
        for key, value in requests.items():
            name, _, index = key.partition("/")
            section, handler = self._handlers[name]
            try:
                said = handler(int(index), value) if index else handler(value)
                self.messages[section] = said if isinstance(said, str) else ""
            except (ValueError, OSError) as error:
                self.messages[section] = f"Refused: {error}"
            self.changed.add("messages")

    def _request_handlers(self) -> dict[str, tuple[str, Any]]:
        """Request name: (the page's section that shows its message, what applies it)."""
        return {
            "skills": ("skills", self.request_skills),
            "weight": ("weights", self.set_weight),
            "tau": ("weights", self.set_tau),
            "preset": ("preferences", self.set_preset),
            "value": ("preferences", self.set_value),
            "step_cost": ("preferences", self.set_step_cost),
            "pref_seed": ("context", self.set_pref_seed),
            "draw_context": ("context", lambda _: self.draw_context()),
            "context_preset": ("context", self.set_context_preset),
            "leading": ("context", self.set_leading),
            "apply_bandit_weight": ("context", lambda _: self.apply_bandit_weight()),
            "load_state": ("context", self.load_state),
            "save_state": ("context", self.save_state),
            "layout": ("watch", self.set_layout),
            "new_layout": ("watch", lambda _: self._start(random_layout(self.rng))),
            "restart": ("watch", lambda _: self._start(self.layout)),
            "play": ("watch", self.play),
            "step": ("watch", lambda count: [self.step() for _ in range(count)]),
            "speed": ("watch", self.set_speed),
            "at_end": ("watch", self.set_at_end),
            "board_rate": ("watch", self.set_board_rate),
            "start_run": ("bandit", lambda request: self.start_run(**request)),
            "pause_run": ("bandit", self.pause_run),
            "stop_run": ("bandit", lambda _: self.stop_run()),
        }

    # -- skills ----------------------------------------------------------------------------

    def request_skills(self, spec: str) -> str:
        """Load other skills in the background (shipped, oracle or a directory)."""
        if self.run and self.run.state in ("running", "paused"):
            raise ValueError("a bandit run is going on these skills: stop it first")
        if self._loading:
            raise ValueError(f"still loading skills {self._loading[0]!r}; wait for them")
        spec = spec.strip()
        future = self._loader.submit(load_skills, spec, self.truth_layouts, self.max_steps)
        self._loading = (spec, future)
        self.changed.add("skills")
        return f"loading skills {spec!r} ..."

    @property
    def loading(self) -> str:
        """The skills being loaded ("" when none)."""
        return self._loading[0] if self._loading else ""

    # -- weights ---------------------------------------------------------------------------

    @property
    def weights(self) -> np.ndarray:
        """The manual weights on the simplex."""
        return self.raw_weights / self.raw_weights.sum()

    def set_weight(self, i: int, value: float) -> None:
        raw = self.raw_weights.copy()
        raw[i] = value
        if not 0.0 <= value <= 1.0:
            self.changed.add("sliders")  # back to the weights kept
            raise ValueError(f"a skill's weight must be in [0, 1], got {value}")
        if not raw.any():
            self.changed.add("sliders")
            shown = ", ".join(f"{w:.2f}" for w in self.weights)
            raise ValueError(f"the weights cannot all be 0; the agent keeps w = ({shown})")
        self.raw_weights = raw
        self._decide()

    def set_tau(self, tau: float) -> None:
        if not (np.isfinite(tau) and tau > 0):
            raise ValueError(f"tau must be a finite number > 0, got {tau}; it stays {self.tau:g}")
        self.tau = float(tau)
        self._decide()

    # -- preferences -----------------------------------------------------------------------

    def set_preset(self, preset: str) -> None:
        if preset not in PREFERENCE_PRESETS:
            raise ValueError(
                f"preset must be one of {', '.join(PREFERENCE_PRESETS)}, got {preset!r}"
            )
        self.preset = preset
        if preset != "custom":
            preference = Preference(preset, self.pref_seed)
            self.values = preference.values(self.context if preference.contextual else None)
            self.step_cost = preference.step_cost
        self.changed.add("prefs")
        self._curve()

    def set_value(self, k: int, value: float) -> None:
        if not np.isfinite(value):
            raise ValueError(f"the value of {OBJECTS[k]} must be a finite number, got {value}")
        self.values = self.values.copy()
        self.values[k] = value
        self.preset = "custom"
        self.changed.add("preset")
        self._curve()

    def set_step_cost(self, cost: float) -> None:
        if not (np.isfinite(cost) and cost >= 0):
            raise ValueError(f"the step cost must be a finite number >= 0, got {cost}")
        self.step_cost = float(cost)
        self.preset = "custom"
        self.changed.add("preset")
        self._curve()

    def _curve(self) -> None:
        self.mu = self.truth.curve(self.values, self.step_cost)
        self.best = (float(GRID[self.mu.argmax()]), float(self.mu.max()))
        self.changed.add("curve")

    # -- context ---------------------------------------------------------------------------

    def set_pref_seed(self, seed: int) -> None:
        if int(seed) != seed or seed < 0:
            raise ValueError(f"the hidden function's seed must be a whole number >= 0, got {seed}")
        self.pref_seed = int(seed)
        self._context_changed()

    def draw_context(self) -> None:
        self.context = Preference("paper-contextual", self.pref_seed).context(self.rng)
        self.changed.add("context_controls")
        self._context_changed()

    def set_context_preset(self, name: str) -> None:
        if name not in CONTEXT_PRESETS:
            raise ValueError(f"context preset must be one of {', '.join(CONTEXT_PRESETS)}")
        self.context = np.full(CONTEXT_DIM, CONTEXT_PRESETS[name])
        self.changed.add("context_controls")
        self._context_changed()

    def set_leading(self, text: str) -> None:
        numbers = parse_numbers(text, f"x[0:{LEADING}]", range(1, LEADING + 1), 0.0, CONTEXT_HIGH)
        context = self.context.copy()
        context[: len(numbers)] = numbers
        self.context = context
        self.changed.add("context_controls")
        self._context_changed()

    @property
    def oracle_for_context(self) -> tuple[float, float]:
        """w*(x) and mu(w*(x), x) under paper-contextual with the hidden function's seed."""
        preference = Preference("paper-contextual", self.pref_seed)
        return self.truth.best(preference.values(self.context), preference.step_cost)

    def load_state(self, path: str) -> None:
        """A contextual bandit from its `state_dict()` saved as JSON, or from a run's checkpoint.

        A checkpoint of `lab sweep` (`checkpoints/<group>.json`) holds many runs: `PATH#RUN`
        picks the run named RUN, and `PATH` alone its first contextual run.
        """
        file, _, name = path.partition("#")
        try:
            state = json.loads(Path(file).read_text())
        except json.JSONDecodeError as error:
            raise ValueError(f"{file} is not JSON: {error}") from None
        if "runs" in state:
            state = checkpointed_bandit(state, file, name)
        elif name:
            raise ValueError(f"{file} holds one bandit, not runs: drop #{name}")
        bandit = bandits.from_state_dict(state)
        if not bandit.takes_context or bandit.context_dim != CONTEXT_DIM:
            raise ValueError(
                f"{path} holds a {bandit.name} bandit; the context panel needs a contextual one "
                f"({', '.join(bandits.CONTEXTUAL)}) over {CONTEXT_DIM}-dim contexts"
            )
        self.loaded, self.context_bandit = bandit, "loaded"
        self.pref_seed = bandit.seed  # a run's hidden function is seeded like its bandit
        self.changed.add("context_controls")
        self._context_changed()

    def save_state(self, path: str) -> str:
        """The last bandit run's `state_dict()` as JSON (load it back in the context panel)."""
        if self.run is None:
            raise ValueError("no bandit run to save: start one in Bandit mode")
        with self.run.lock:
            state = self.run.bandit.state_dict()
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(state))
        return f"saved {self.run.spec.bandit}'s state (t = {state['t']}) to {path}"

    def apply_bandit_weight(self) -> None:
        if self.bandit_weight is None:
            raise ValueError(
                "no contextual bandit's weight to apply: start linucb or lints in Bandit mode, "
                "or load a saved state"
            )
        self.raw_weights = self.bandit_weight.copy()
        self.changed.add("sliders")
        self._decide()

    def _context_changed(self) -> None:
        if self.preset == "paper-contextual":
            self.values = Preference("paper-contextual", self.pref_seed).values(self.context)
            self.changed.add("prefs")
            self._curve()
        self.bandit_weight = None
        if self.context_bandit == "loaded":
            self.bandit_weight = self.loaded.best_weight(self.context)
        elif self.context_bandit == "run":
            self.bandit_weight = self.run.choose(self.context)
        self.changed.add("context")

    # -- the watched agent -----------------------------------------------------------------

    def set_layout(self, text: str) -> None:
        try:
            cells = [int(part) for part in re.split(r"[,\s]+", text.strip()) if part]
        except ValueError:
            cells = []
        if len(cells) != len(OBJECTS) + 1:
            raise ValueError(
                f"a layout is 7 board cells row * 10 + col (the agent, then {', '.join(OBJECTS)}); "
                f"got {text!r}"
            )
        self._start(check_layout(cells))

    def play(self, playing: bool) -> None:
        if playing and self.over:
            self._start(self.layout)
        self.playing = bool(playing)
        self.changed.add("status")

    def set_speed(self, speed: float) -> None:
        if not 1 <= speed <= MAX_SPEED:
            raise ValueError(f"speed must be 1 to {MAX_SPEED} steps/s, got {speed}")
        self.speed = float(speed)

    def set_board_rate(self, rate: float) -> None:
        if not 0 <= rate <= MAX_BOARD_RATE:
            raise ValueError(f"the 3-D board takes 0 to {MAX_BOARD_RATE} updates/s, got {rate}")
        self.board_rate = float(rate)

    def set_at_end(self, choice: str) -> None:
        if choice not in AT_END:
            raise ValueError(f"at an episode's end: one of {', '.join(AT_END)}, got {choice!r}")
        self.at_end = choice

    def tick(self) -> None:
        """One step of the agent (while playing); after an episode, what `at_end` says."""
        if not self.over:
            self.step()
        elif self.at_end == "pause":
            self.playing = False
            self.changed.add("status")
        else:
            self._start(random_layout(self.rng) if self.at_end == "new layout" else self.layout)

    def step(self) -> None:
        """The composed agent's greedy action (Eq. 9 at the current weights and tau)."""
        if self.over:
            raise ValueError("the episode is over: press Restart or New layout")
        self.action = self.next_action
        self.obs, _, terminated, truncated, info = self.env.step(np.array([self.action]))
        self.steps = int(info["steps"][0])
        collected = int(info["collected"][0])
        self.ret += self.values[collected] if collected >= 0 else -self.step_cost
        self.changed |= {"frame", "status"}
        if terminated[0] or truncated[0]:
            self.over, self.collected = True, collected
            self.episodes += 1
            what = f"collected {OBJECTS[collected]}" if collected >= 0 else "collected nothing"
            self.last_episode = (
                f"episode {self.episodes}: {what} in {self.steps} steps, return {self.ret:.2f}"
            )
        else:
            self._look()

    def _start(self, layout: np.ndarray) -> None:
        self.layout = np.asarray(layout, dtype=np.int64)
        self.obs, _ = self.env.reset(options={"layout": self.layout})
        self.steps, self.ret, self.action, self.over, self.collected = 0, 0.0, None, False, -1
        self.maps = self.source.maps(self.layout[None])[:, 0]  # [n_skills, 58, 5]
        self.changed |= {"layout", "frame"}
        self._look()
        self._decide()

    def _look(self) -> None:
        """After the agent moved: the skills' Q at its cell, and its next action."""
        self.q_here = self.source.q(self.obs, self.env.state)[:, 0]  # [n_skills, 5]
        self._choose()

    def _decide(self) -> None:
        """After the weights or tau changed: the composed value map and the next action."""
        self.composed = skills.compose(self.maps, self.weights, self.tau)  # [58, 5]
        self.changed |= {"weights", "maps"}
        self._choose()

    def _choose(self) -> None:
        """Eq. 9 at the agent's cell, greedy: the action the next step takes."""
        self.next_action = int(np.argmax(skills.compose(self.q_here, self.weights, self.tau)))
        self.changed.add("status")

    @property
    def agent(self) -> int:
        return int(self.env.state[0, 0])

    # -- bandit mode -----------------------------------------------------------------------

    def start_run(self, bandit: str, params: str, seed: int, iterations: int) -> None:
        """Start Algorithm 1 with `bandit` (its preset: paper-contextual for a contextual one)."""
        if self.run and self.run.state in ("running", "paused"):
            raise ValueError("a bandit run is going: stop it first")
        if self.loading:
            raise ValueError("skills are loading: start the run when they are ready")
        if bandit not in bandits.NAMES:
            raise ValueError(f"unknown bandit {bandit!r}; one of {', '.join(bandits.NAMES)}")
        if int(seed) != seed or seed < 0 or int(iterations) != iterations or iterations < 1:
            raise ValueError(f"seed must be >= 0 and iterations >= 1, got {seed} and {iterations}")
        contextual = bandit in bandits.CONTEXTUAL
        preset = "paper-contextual" if contextual else "paper"
        spec = RunSpec(bandit, parse_params(bandit, params), int(seed), preset)
        bandits.make(spec.bandit, seed=spec.seed, **spec.params)  # refuses bad values now
        self.runs_started += 1
        record = self.record
        if record and self.runs_started > 1:
            record = record.with_name(f"{record.stem}-{self.runs_started}{record.suffix}")
        source = load_source(self.skills_spec)  # its own: the run's thread uses it
        self.run = BanditRun(spec, source, self.truth, int(iterations), self.max_steps, record)
        if contextual:
            self.context_bandit, self.pref_seed = "run", spec.seed
            self.changed.add("context_controls")
            self._context_changed()
        self.changed.add("bandit")

    def pause_run(self, paused: bool) -> None:
        if self.run is None or self.run.state not in ("running", "paused"):
            raise ValueError("no bandit run is going: start one")
        self.run.pause() if paused else self.run.resume()
        self.changed.add("bandit")

    def stop_run(self) -> None:
        if self.run is None or self.run.state not in ("running", "paused"):
            raise ValueError("no bandit run is going: start one")
        self.run.stop()
        self.changed.add("bandit")

    # -- the loop's housekeeping -----------------------------------------------------------

    def poll(self) -> None:
        """Take in what the background threads finished: loaded skills, a run's iterations."""
        if self._loading and self._loading[1].done():
            (spec, future), self._loading = self._loading, None
            try:
                self.source, self.truth = future.result()
            except Exception as error:  # whatever a bad library does: shown, the old skills stay
                self.messages["skills"] = f"Refused: could not load skills {spec!r}: {error}"
            else:
                self.skills_spec, self.tau = spec, self.source.tau
                self.messages["skills"] = f"loaded skills {spec!r}"
                self._curve()
                self._start(self.layout)
                self._context_changed()
            self.changed |= {"skills", "messages", "sliders"}
        run = self.run
        if run is None:
            return
        view = run.view
        if view is not self._seen_view:
            self._seen_view = view
            choice = view.choice
            if self.context_bandit == "run" and choice and choice[0] is self.context:
                if self.bandit_weight is None or not np.array_equal(self.bandit_weight, choice[1]):
                    self.bandit_weight = choice[1]
                    self.changed.add("context")
        if run.error and self.messages.get("bandit") != run.error:
            self.messages["bandit"] = run.error
            self.changed.add("messages")

    def close(self) -> None:
        """Stop the bandit run (closing its recording) and the skill loader."""
        if self.run:
            self.run.stop()
        self._loader.shutdown(wait=False, cancel_futures=True)


class LiveGui:
    """A session served: its page (a viser server) and the loop thread, until `close()`."""

    def __init__(self, session: Session, host: str = "127.0.0.1", port: int = 8080) -> None:
        from lab.gui_page import Page  # viser loads only for the GUI

        self.session = session
        self.page = Page(session, host, port)
        self.url: str = self.page.url
        self._stop = threading.Event()
        self._loop = threading.Thread(target=self._serve, name="gui-loop", daemon=True)
        self._loop.start()

    def _serve(self) -> None:
        """The loop: apply the newest requests, step the agent on time, show what changed."""
        session, mailbox = self.session, self.page.mailbox
        due = time.monotonic()
        while not self._stop.is_set():
            mailbox.wait(due - time.monotonic() if session.playing else 0.1)
            session.apply(mailbox.take())
            session.poll()
            now = time.monotonic()
            if session.playing and now >= due:
                session.tick()
                due = max(due + 1.0 / session.speed, now)
            elif not session.playing:
                due = now
            self.page.show(session)

    @property
    def alive(self) -> bool:
        return self._loop.is_alive()

    def close(self) -> None:
        """Stop the loop, the bandit run (closing its recording) and the server."""
        self._stop.set()
        self._loop.join()
        self.session.close()
        self.page.stop()


def gui(command: GuiCommand) -> None:
    """Serve the live web GUI: compose the skills by hand, watch the agent, run bandits."""
    with skills.use_threads(command.threads):
        print(f"loading skills {command.skills!r} and the oracle's truth ...", flush=True)
        try:
            session = Session(
                command.skills,
                command.truth_layouts,
                command.max_steps,
                command.seed,
                command.record,
            )
        except KeyboardInterrupt:
            print("lab gui stopped.", flush=True)
            return
        live = LiveGui(session, command.host, command.port)
        if not is_loopback(command.host):
            print(
                f"warning: serving on {command.host}, not loopback: anyone who can reach this "
                "machine can use the page (it has no login)",
                flush=True,
            )
        print(f"lab gui: {live.url}  (Ctrl-C stops it)", flush=True)
        try:
            while live.alive:
                time.sleep(0.2)
        except KeyboardInterrupt:
            print("\nstopping ...", flush=True)
        finally:
            live.close()
        if session.runs_started and session.record:
            print(f"recording: {session.record} (later runs beside it: -2, -3, ...)", flush=True)
        print("lab gui stopped.", flush=True)
