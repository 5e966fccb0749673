"""`lab gui` never dies (issue 17, item 1): a seeded random walk over the real page's controls in
a real browser (Debian's chromium via playwright, as tests/test_gui.py drives it), against a
fresh server in this process on the oracle skills.

After every action the server must go on (the loop alive, the page's URL answering 200, the page
connected), no "Failed: ..." line may show (that is an unexpected exception said by
`Session.recover` or `Session.apply`: a bug; "Refused: ..." lines are fine), and every panel
must be consistent: the context panel names the bandit that answers for x (the live run, never
showing an older t than it had reached at the previous check; the loaded state; or none), each
typed field holds the value in use or beside its refusal, and the weights' words and slider
agree with the weights in use.

The session's own invariants (which bandit answers the context panel) are checked at every turn
of the loop thread, between its requests and its showing the page, where the loop is not
mid-change (`LoopWatch`); the page's text, fields and sliders are read once per action in one
JavaScript call, retried until they agree with the session or `DOM_TIMEOUT_S` passes.

The walk's actions: every button (Load skills with oracle, shipped or a bad spec; Play, Pause,
Step, New layout, Restart, Set layout; Draw random context, Set x[0:5], Apply the bandit's
weight; the upload of a bandit state, good or bad, and each download; Start with any of the
eight algorithms, Pause run, Resume run, Stop run, Watch its episodes), the dropdowns, the
sliders by keyboard, the right panel's tabs, and every text field typed with good and bad text.
They depend on the seed alone (what they meet depends on timing too: whether a run is still
going, say).

A failure names the walk's seed and its last actions. Each test saves a screenshot of the page as
it ended, pass or fail, to `tests/screenshots/<test name>.png`.
"""

from __future__ import annotations

import http.client
import json
import math
import re
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np
import pytest
from playwright.sync_api import Download, Page, expect
from servers import free_ports
from test_gui import SCREENSHOTS, W, browser, choose, click, control, open_page, slide

import bandits
import skills
from lab.env.game import OBJECTS, random_layout
from lab.gui.bandit_view import default_params
from lab.gui.context_panel import CONTEXT_PRESETS
from lab.gui.downloads import KINDS
from lab.gui.page import EDITS_SETTLE_S, PICK_PRESET
from lab.gui.preferences_panel import PREFERENCE_PRESETS
from lab.gui.server import LiveGui
from lab.gui.session import Session
from lab.gui.watch_panel import AT_END
from lab.loop.preferences import Preference

__all__ = ["browser"]  # the browser fixture, shared with test_gui

SEEDS = (17, 2026, 4)
ACTIONS = 130
"""Actions a walk takes."""
SETTLE_S = EDITS_SETTLE_S + 0.06
"""After an action, how long its request is given to reach the server before the loop is
waited for (a button that reads fields waits `EDITS_SETTLE_S` before it asks)."""
QUIET_TIMEOUT_S = 30.0
DOM_TIMEOUT_S = 5.0
"""How long the page is given to show what the session holds."""
LOG_SHOWN = 25
"""The last actions a failure lists."""

NUMBERS = ("0.5", "1e3", "-1", "0", "abc", "", "nan", "inf", "1.5", "7", "2", "0.05", "1e-3")
NUMBERS += (" 3 ", "1,2")
"""What the walk types into a number's field: good and bad input mixed."""
SKILL_SPECS = ("oracle", "shipped", "oracle", "shipped", "nope", "", "/no/such/skills")
LAYOUTS = ("22 27 88 18 72 81 11", "0 1 2 3 4 5 6", "22 22 88 18 72 81 11", "1 2 3", "abc", "")
LAYOUTS += ("22,27,88,18,72,81,11", "22 27 88 18 72 81 111")
PARAMS = ("", "alpha=0.5", "v1=0.5, rho=0.7", "gamma=0.2", "tau=0.1", "alpha=1, l2_lambda=0.5")
PARAMS += ("nope=1", "alpha=abc", "alpha=-1", "rho=2", "alpha", "=1", "v1=nan", "R=0.01, delta=2")
ITERATIONS = ("30", "100", "200", "30", "60")
"""A Start's iterations, short runs mostly (the iterations field also gets `NUMBERS`)."""
LEADING = ("1, 2, 3", "0 5", "2.5, 2.5, 2.5, 2.5, 2.5", "1 2 3 4 5 6", "5, 5")
UPLOADS = ("linucb.json", "linucb.json", "hoo.json", "not-json.json", "empty.json", "{}.json")
UPLOADS += ("downloaded",)
"""What the walk uploads as a bandit state: files `bandit_files` makes, or the last state the
page sent for download ("downloaded"; linucb.json before any)."""
KEYS = ("ArrowLeft", "ArrowRight", "Home", "End")
SPEED, BOARD = "speed (steps/s)", "3-D board (updates/s)"

LEFT_TEXTS = ("skills", "w typed", "tau", *(f"v({name})" for name in OBJECTS), "step cost")
LEFT_TEXTS += ("hidden seed", "x[0:5]")
TAB_TEXTS = {"Watch": ("layout",), "Bandit mode": ("parameters", "seed", "iterations")}
SLIDERS = {W: "", SPEED: "Watch", BOARD: "Watch"}
"""The sliders, by the right panel's tab that holds them ("": the w slider, in the left panel)."""

SNAPSHOT = """labels => {
  const found = {};
  for (const label of document.querySelectorAll("label")) {
    const name = label.textContent.trim();
    if (!labels.includes(name) || name in found) continue;
    const named = document.getElementById(label.getAttribute("for"));
    const thumb = named && named.querySelector('[role="slider"]');
    if (thumb) { found[name] = thumb.getAttribute("aria-valuenow"); continue; }
    const input = named && named.tagName === "INPUT" ? named
      : label.parentElement.parentElement.parentElement.querySelector("input");
    found[name] = input ? input.value : null;
  }
  const connected = document.querySelector(".tabler-icon-cloud-check") !== null;
  return {connected, text: document.body.innerText, controls: found};
}"""
"""JavaScript: the page's text, whether it shows viser's connected mark, and the value of each
control `labels` names (a slider's aria-valuenow, else its input's value)."""
CONTEXT_LINE = re.compile(r"x: 100 numbers in \[0, 5\], mean [\d.]+\s*\n+\s*(bandit[^\n]*)")
LIVE_OR_LOADED = re.compile(r"^bandit \((\w+), (live run|loaded), t = (\d+)\)")
WEIGHTS_WORDS = re.compile(r"w = (\d\.\d\d) on the simplex")


def flat(text: str) -> str:
    """`text` with each run of whitespace one space (as markdown renders it)."""
    return " ".join(text.split())


class LoopWatch:
    """Counts the loop thread's turns, and checks the session's invariants at each, just before
    the loop shows the page (its requests applied and its background work taken in): which
    bandit answers the context panel, and that no "Failed" line is said. Whatever it finds is
    kept in `broken`, each finding once, at the first turn it held (the loop itself is never
    disturbed)."""

    def __init__(self, live: LiveGui) -> None:
        self.turns = 0
        self.broken: list[str] = []
        self._found: set[str] = set()
        self._lock = threading.Lock()
        show = live.page.show

        def watched(session: Session) -> None:
            try:
                found = session_breaks(session)
            except Exception as error:  # a check that cannot even read the session
                found = [f"the session could not be checked: {error!r}"]
            with self._lock:
                new = [said for said in found if said not in self._found]
                self._found.update(new)
                self.broken.extend(f"loop turn {self.turns}: {said}" for said in new)
            show(session)
            with self._lock:
                self.turns += 1

        live.page.show = watched


def session_breaks(session: Session) -> list[str]:
    """What is inconsistent in the session now (see `LoopWatch`)."""
    found = []
    which, run = session.context_bandit, session.run
    if which not in ("", "run", "loaded"):
        found.append(f"context_bandit is {which!r}")
    if which == "run" and (run is None or not run.bandit.takes_context):
        found.append(f"the context panel asks the run, a {run and run.spec.bandit} run")
    if which == "loaded" and session.loaded is None:
        found.append("the context panel asks a loaded bandit, and none is loaded")
    if which == "" and session.bandit_weight is not None:
        found.append(f"no bandit answers the context panel, yet it has {session.bandit_weight}")
    for where, said in (*session.messages.items(), *session.refusals.items()):
        if "Failed" in said:
            found.append(f"{where} says {said!r}")
    return found


@dataclass
class Typed:
    """A typed number's field: its label, its request key, the value in use, and how near the
    field's number must be to it."""

    label: str
    key: str
    value: Callable[[Session], float]
    within: float = 0.0


TYPED_FIELDS = (
    Typed("tau", "tau", lambda s: s.tau),
    Typed("w typed", "w_typed", lambda s: s.weights[0], 1e-6),  # shown to 6 decimals
    *(
        Typed(f"v({name})", f"value/{k}", lambda s, k=k: s.values[k])
        for k, name in enumerate(OBJECTS)
    ),
    Typed("step cost", "step_cost", lambda s: s.step_cost),
    Typed("hidden seed", "pref_seed", lambda s: s.pref_seed),
)


class Walk:
    """Drives the page (`act`, `start`, ...) and checks it (`check`), keeping a log of what it
    did for a failure to show."""

    def __init__(self, page: Page, live: LiveGui, watch: LoopWatch, seed: int, files: Path) -> None:
        self.page, self.live, self.watch, self.seed = page, live, watch, seed
        self.rng = np.random.default_rng(seed)
        self.files = files
        """the files the walk uploads (`bandit_files`), and under downloads/ what it got"""
        self.downloads: list[Download] = []
        page.on("download", self.downloads.append)
        self.log: list[str] = []
        self.tab = "Watch"
        self.checks = 0
        self._live_t: tuple[Any, int] | None = None
        """(the run, its t) as the previous check saw them, while its run answered for x"""
        parts = urlsplit(live.url)
        self._host, self._port, self._path = parts.hostname, parts.port, f"/?{parts.query}"
        self._actions: dict[str, tuple[float, Callable[[], str]]] = {
            "type": (14.0, self.type_text),
            "load skills": (2.0, self.load_skills),
            "watch button": (6.0, self.watch_button),
            "set layout": (1.5, lambda: self.enter("layout", LAYOUTS, "Set layout")),
            "draw context": (2.0, lambda: self.press("Draw random context")),
            "set x": (1.5, lambda: self.enter("x[0:5]", LEADING + NUMBERS, "Set x[0:5]")),
            "apply weight": (2.0, lambda: self.press("Apply the bandit's weight")),
            "upload": (2.0, self.upload),
            "download": (2.0, lambda: self.press(self.pick(tuple(KINDS.values())))),
            "start": (5.0, self.start_random),
            "run button": (5.0, self.run_button),
            "dropdown": (4.0, self.dropdown),
            "slider": (4.0, self.slider),
            "tab": (1.0, lambda: self.to_tab(self.pick(("Watch", "Bandit mode")))),
        }

    # -- acting ------------------------------------------------------------------------------

    def pick(self, options: tuple[str, ...]) -> str:
        return options[int(self.rng.integers(len(options)))]

    def act(self) -> str:
        """One random action; what it did, in words."""
        names = list(self._actions)
        weights = np.array([self._actions[name][0] for name in names])
        name = names[int(self.rng.choice(len(names), p=weights / weights.sum()))]
        return self._actions[name][1]()

    def to_tab(self, tab: str) -> str:
        """The right panel's `tab` selected ("" for a control outside it: none)."""
        if not tab or tab == self.tab:
            return ""
        self.page.get_by_role("tab", name=tab).click()
        expect(self.page.get_by_role("tab", name=tab)).to_have_attribute("aria-selected", "true")
        self.tab = tab
        return f"tab {tab}; "

    def fill(self, label: str, text: str) -> str:
        tab = next((t for t, labels in TAB_TEXTS.items() if label in labels), "")
        went = self.to_tab(tab)
        control(self.page, label).fill(text)
        return f"{went}{label} := {text!r}"

    def press(self, button: str, tab: str = "") -> str:
        went = self.to_tab(tab)
        click(self.page, button)
        return f"{went}press {button}"

    def enter(self, label: str, texts: tuple[str, ...], button: str) -> str:
        return f"{self.fill(label, self.pick(texts))}, {self.press(button)}"

    def type_text(self) -> str:
        """Any text field, typed with text from the pool that suits it."""
        label = self.pick((*LEFT_TEXTS, *(label for ls in TAB_TEXTS.values() for label in ls)))
        if label == "layout":  # a fresh valid layout among the pool's
            return self.fill(
                label, self.pick((*LAYOUTS, " ".join(map(str, random_layout(self.rng)))))
            )
        pools = {
            "skills": SKILL_SPECS,
            "parameters": (*PARAMS, *(default_params(name) for name in bandits.NAMES)),
            "iterations": ITERATIONS + NUMBERS,
            "x[0:5]": LEADING + NUMBERS,
        }
        return self.fill(label, self.pick(pools.get(label, NUMBERS)))

    def load_skills(self) -> str:
        return self.enter("skills", SKILL_SPECS, "Load skills")

    def watch_button(self) -> str:
        return self.press(self.pick(("Play", "Pause", "Step", "New layout", "Restart")), "Watch")

    def upload(self) -> str:
        return self.upload_file(self.pick(UPLOADS))

    def upload_file(self, name: str) -> str:
        """File `name` of `UPLOADS` uploaded with the Context panel's button, as a person picks
        a file."""
        path = self.files / ("linucb.json" if name == "downloaded" else name)
        states = [got for got in self.downloads if got.suggested_filename.endswith(".json")]
        if name == "downloaded" and states:
            path = self.files / "downloads" / states[-1].suggested_filename
            states[-1].save_as(path)
        with self.page.expect_file_chooser() as chooser:
            click(self.page, "Upload a bandit state")
        chooser.value.set_files(path)
        return f"upload {path.relative_to(self.files)}"

    def choose_algorithm(self, algorithm: str) -> str:
        """`algorithm` chosen in Bandit mode; its parameters shown at their defaults."""
        went = self.to_tab("Bandit mode")
        view = self.live.page.bandit
        before = view.algorithm_dropdown.value
        choose(self.page, "algorithm", algorithm)
        if algorithm != before:  # the page fills in its default parameters
            until(lambda: view.params_input.value == default_params(algorithm), "its defaults")
            expect(control(self.page, "parameters")).to_have_value(default_params(algorithm))
        return f"{went}algorithm := {algorithm}"

    def start(self, algorithm: str, iterations: str) -> str:
        """Start `algorithm` for `iterations` (as typed), with the parameters its field holds
        (the defaults, if the algorithm changed)."""
        chose = self.choose_algorithm(algorithm)
        return f"{chose}, {self.fill('iterations', iterations)}, {self.press('Start')}"

    def start_random(self) -> str:
        algorithm = self.pick(bandits.NAMES)
        return self.start(algorithm, self.pick(ITERATIONS + NUMBERS[:4]))

    def run_button(self) -> str:
        buttons = ("Pause run", "Resume run", "Stop run", "Watch its episodes")
        return self.press(self.pick(buttons), "Bandit mode")

    def dropdown(self) -> str:
        label, options = [
            ("preset", PREFERENCE_PRESETS),
            ("context preset", (PICK_PRESET, *CONTEXT_PRESETS)),
            ("at episode end", AT_END),
            ("algorithm", bandits.NAMES),
        ][int(self.rng.integers(4))]
        option = self.pick(tuple(options))
        if label == "algorithm":
            return self.choose_algorithm(option)
        went = self.to_tab("Watch" if label == "at episode end" else "")
        choose(self.page, label, option)
        return f"{went}{label} := {option}"

    def slider(self) -> str:
        label, key = self.pick(tuple(SLIDERS)), self.pick(KEYS)
        went = self.to_tab(SLIDERS[label])
        slide(self.page, label, key)
        return f"{went}{label} slider: {key}"

    def step(self, number: int, action: Callable[[], str]) -> None:
        """`action` taken and logged, then the checks."""
        self.log.append(f"{number}: (failed midway: see the error)")
        self.log[-1] = f"{number}: {action()}"
        self.check()

    # -- checking ----------------------------------------------------------------------------

    def quiet(self) -> None:
        """Give the loop time: the action's request taken and the skills loaded, then the end
        of a turn (of the one that took them, or a later one: it showed what they changed)."""
        time.sleep(SETTLE_S)
        session, mailbox = self.live.session, self.live.page.mailbox

        def taken() -> bool:  # the mailbox says whether it is empty only by its dict
            return not mailbox._latest and not session.loading

        until(taken, "the loop to take requests")
        turns = self.watch.turns
        until(lambda: self.watch.turns > turns or not self.live.alive, "the loop to show it")

    def check(self) -> None:
        """Everything the issue asks after an action (see the module docstring)."""
        self.quiet()
        live = self.live
        assert live.alive and live.failure is None, f"the loop ended: {live.failure!r}"
        connection = http.client.HTTPConnection(self._host, self._port, timeout=10)
        try:
            connection.request("GET", self._path)
            answer = connection.getresponse()
            answer.read()
        finally:
            connection.close()
        assert answer.status == 200, f"GET of the page answered {answer.status}"
        assert not self.watch.broken, "\n".join(self.watch.broken)
        self._check_page()
        run = live.session.run
        answers = live.session.context_bandit == "run" and live.session.bandit_weight is not None
        self._live_t = (run, run.view.t) if answers else None
        self.checks += 1

    def _check_page(self) -> None:
        """The page agrees with the session, within `DOM_TIMEOUT_S` (the session read again at
        each try). While the agent plays, a new layout may come every few steps, faster than
        a loaded machine shows each: the page's layout may then be any the server held during
        the check."""
        labels = [*LEFT_TEXTS, *TAB_TEXTS[self.tab]]
        labels += [label for label, tab in SLIDERS.items() if tab in ("", self.tab)]
        end = time.monotonic() + DOM_TIMEOUT_S
        held: set[str] = set()  # the layouts the server held during the check
        while True:
            held.add(self.live.page.layout_input.value)
            shown = self.page.evaluate(SNAPSHOT, labels)
            held.add(self.live.page.layout_input.value)
            wrong = self._disagreements(shown, labels, held)
            if not wrong or time.monotonic() > end:
                break
            time.sleep(0.1)
        assert not wrong, "the page disagrees with the session:\n" + "\n".join(wrong)

    def _disagreements(self, shown: dict[str, Any], labels: list[str], held: set[str]) -> list[str]:
        session, handles = self.live.session, self._text_handles()
        text, controls = shown["text"], shown["controls"]
        wrong = [] if shown["connected"] else ["the page shows viser's disconnected state"]
        wrong += [f"the page says: {line}" for line in text.splitlines() if "Failed" in line]
        missing = [label for label in labels if controls.get(label) is None]
        wrong += [f"no control {label!r} found" for label in missing]
        for label, handle in handles.items():
            if label not in controls or controls[label] == handle.value:
                continue
            if label == "layout" and session.playing and controls[label] in held:
                continue
            wrong.append(f"{label} shows {controls[label]!r}, the server has {handle.value!r}")
        wrong += self._typed_disagreements(session, controls, flat(text))
        wrong += self._context_disagreements(session, text)
        w = session.weights[0]
        words = WEIGHTS_WORDS.search(text)
        if words is None or words[1] != f"{w:.2f}":
            wrong.append(f"the weights say {words and words[0]!r}, w in use is {w}")
        sliders = {W: w, SPEED: session.speed, BOARD: session.board_rate}
        for label, value in sliders.items():
            if label in controls and not near(controls[label], value, 0.01 + 1e-9):
                wrong.append(f"slider {label!r} at {controls[label]!r}, in use {value}")
        return wrong

    def _text_handles(self) -> dict[str, Any]:
        """The server's handle of each text field, by its label."""
        page = self.live.page
        handles = {
            "skills": page.skills_input,
            "w typed": page.w_input,
            "tau": page.tau_input,
            "step cost": page.step_cost_input,
            "hidden seed": page.pref_seed_input,
            "x[0:5]": page.leading_input,
            "layout": page.layout_input,
            "parameters": page.bandit.params_input,
            "seed": page.bandit.run_seed_input,
            "iterations": page.bandit.iterations_input,
        }
        handles.update((f"v({name})", page.value_inputs[k]) for k, name in enumerate(OBJECTS))
        return handles

    @staticmethod
    def _typed_disagreements(session: Session, controls: dict[str, Any], text: str) -> list[str]:
        """Each typed number's field holds the value in use, or its refusal shows beside it."""
        wrong = []
        for typed in TYPED_FIELDS:
            shown, refusal = controls.get(typed.label), session.refusals.get(typed.key)
            if shown is None:
                continue
            if refusal is not None:
                if flat(refusal) not in text:
                    wrong.append(f"{typed.label}'s refusal {refusal!r} is not shown")
            elif not near(shown, typed.value(session), typed.within):
                wrong.append(
                    f"{typed.label} shows {shown!r} unrefused, in use {typed.value(session)!r}"
                )
        return wrong

    def _context_disagreements(self, session: Session, text: str) -> list[str]:
        """The context panel names the bandit that answers for x, at its t (a live run's no
        older than at the previous check), or says none does."""
        found = CONTEXT_LINE.search(text)
        if found is None:
            return ["the context panel shows no x and bandit"]
        line, which, run = found[1], session.context_bandit, session.run
        said = f"the context panel says {line!r}"
        if which == "":
            return [] if line.startswith("bandit: none yet") else [f"{said}; no bandit answers"]
        if line.startswith("bandit: asking"):
            going = run is not None and run.state == "running"
            return [] if which == "run" and going else [f"{said}; the {which} bandit is idle"]
        named = LIVE_OR_LOADED.match(line)
        if named is None:
            return [f"{said}; the {which} bandit answers"]
        name, where, t = named[1], named[2], int(named[3])
        if which == "loaded":
            bandit, place = session.loaded, "loaded"
            if (name, where, t) != (bandit.name, place, bandit.t):
                return [f"{said}; the loaded bandit is {bandit.name} at t = {bandit.t}"]
            return []
        if (name, where) != (run.bandit.name, "live run"):
            return [f"{said}; the live run is {run.bandit.name}'s"]
        if self._live_t and self._live_t[0] is run and t < self._live_t[1]:
            return [f"{said}: stale, the run was at t = {self._live_t[1]} at the last check"]
        return []

    def report(self, error: BaseException) -> str:
        """What a failure prints: the seed, the last actions, what went wrong."""
        last = "\n".join(self.log[-LOG_SHOWN:])
        return (
            f"walk seed {self.seed}, after {len(self.log)} actions ({self.checks} checked); the "
            f"last {min(LOG_SHOWN, len(self.log))}:\n{last}\n{type(error).__name__}: {error}"
        )


def near(shown: str, value: float, within: float) -> bool:
    """Whether a field's text is the number `value` (to `within`)."""
    try:
        number = float(shown)
    except ValueError:
        return False
    return math.isfinite(number) and abs(number - float(value)) <= within


def until(done: Callable[[], bool], what: str, seconds: float = QUIET_TIMEOUT_S) -> None:
    end = time.monotonic() + seconds
    while not done():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.01)


def bandit_files(folder: Path, session: Session) -> Path:
    """The files `UPLOADS` names, in `folder`: a linucb trained a little on the session's truth,
    a hoo (not contextual), and three that are no bandit's state."""
    preference, rng = Preference("paper-contextual", 4), np.random.default_rng(0)
    trained = bandits.make("linucb", seed=4, alpha=1.0)
    for _ in range(30):
        x = preference.context(rng)
        w = trained.select(x)
        trained.update(w, session.truth.mean_return(w[0], preference.values(x), 0.1), x)
    (folder / "linucb.json").write_text(json.dumps(trained.state_dict()))
    (folder / "hoo.json").write_text(json.dumps(bandits.make("hoo", seed=0).state_dict()))
    (folder / "not-json.json").write_text("not JSON")
    (folder / "empty.json").write_bytes(b"")
    (folder / "{}.json").write_text("{}")
    (folder / "downloads").mkdir()
    return folder


@pytest.fixture
def live() -> Iterator[LiveGui]:
    """A fresh `lab gui` in this process: oracle skills, a small truth, its first truth
    computed."""
    with skills.use_threads(1):
        session = Session("oracle", truth_layouts=100, max_steps=200)
        served = LiveGui(session, "127.0.0.1", free_ports(1)[0])
        until(lambda: not session.loading, "the first truth")
        yield served
        served.close()


@pytest.fixture
def walk(browser, live: LiveGui, tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[Walk]:
    """A page open on `live`, its loop watched, and a walk over it (seeded by the test's
    `seed` parameter, if any); its screenshot saved at the end, pass or fail."""
    watch = LoopWatch(live)
    page = open_page(browser, live.url)
    files = bandit_files(tmp_path, live.session)
    walking = Walk(page, live, watch, getattr(request, "param", 0), files)
    yield walking
    SCREENSHOTS.mkdir(exist_ok=True)
    page.screenshot(path=SCREENSHOTS / f"{request.node.name}.png")
    page.context.close()


def walked(walk: Walk, actions: list[Callable[[], str]]) -> None:
    """Each of `actions` taken and checked; a failure says the seed and the last actions."""
    try:
        walk.check()
        for number, action in enumerate(actions):
            walk.step(number, action)
    except Exception as error:
        raise AssertionError(walk.report(error)) from error


def test_the_issues_sequence_keeps_the_server_and_the_context_panel_right(walk):
    """LinUCB started and stopped in Bandit mode, HOO started (and let finish), Load skills:
    once `ValueError: hoo takes no context` killed the server; then Draw random context in the
    same state, and the context panel's t followed while a run grows."""
    session = walk.live.session

    def linucb_grown() -> str:
        until(lambda: session.run.view.t >= 20, "linucb to reach t = 20")
        return "linucb reached t >= 20"

    def hoo_finished() -> str:
        until(lambda: not session.run.going, "hoo to finish")
        return "hoo finished"

    def loaded() -> str:
        until(lambda: not session.loading, "the skills to load")
        return "skills loaded"

    walked(
        walk,
        [
            lambda: walk.start("linucb", "200"),
            linucb_grown,
            lambda: "a check later",
            lambda: walk.press("Stop run"),
            lambda: walk.start("hoo", "30"),
            hoo_finished,
            lambda: walk.fill("skills", "oracle") + ", " + walk.press("Load skills"),
            loaded,
            lambda: walk.press("Draw random context"),
            lambda: walk.press("Apply the bandit's weight"),
            lambda: walk.upload_file("linucb.json"),
            lambda: walk.start("hoo", "30"),
            lambda: walk.press("Draw random context"),
            lambda: walk.press("Apply the bandit's weight"),
            lambda: walk.start("lints", "100"),
            lambda: walk.press("Draw random context"),
            lambda: walk.press("Stop run"),
            lambda: walk.press("Load skills"),
            loaded,
            lambda: walk.press("Draw random context"),
        ],
    )
    assert session.context_bandit == "run" and session.run.spec.bandit == "lints"
    assert "Refused" not in session.messages.get("skills", "")


@pytest.mark.slow
@pytest.mark.parametrize("walk", SEEDS, indirect=True, ids=lambda seed: f"seed{seed}")
def test_a_random_walk_over_the_page_never_kills_the_server_nor_leaves_a_panel_wrong(walk):
    walked(walk, [walk.act] * ACTIONS)
    assert walk.checks == ACTIONS + 1
