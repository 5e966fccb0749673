"""`lab gui` in a real browser: Debian's chromium driven by playwright, against a fresh server per
test (in this process, or a real `lab gui` subprocess for Ctrl-C), on the oracle skills.

Each browser test saves a screenshot of the page as it ended, pass or fail, to
`tests/screenshots/<test name>.png` (the folder's contents are not committed). Nothing here
measures time; `benchmarks/gui_speed.py` does. Who may connect is tests/test_gui_security.py's.
"""

import io
import json
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image
from playwright.sync_api import Page, expect
from rerun.chunk import RrdReader
from servers import chromium, free_ports

import bandits
import skills
from lab.gui import pictures
from lab.gui.mailbox import Mailbox
from lab.gui.server import LiveGui
from lab.gui.session import Session
from lab.loop.preferences import Preference
from lab.loop.runs import Runs
from lab.loop.sources import load_source
from lab.loop.specs import RunSpec
from lab.loop.truth import Truth

SCREENSHOTS = Path(__file__).parent / "screenshots"
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
TIMEOUT_MS = 20_000
SHOWN_T = "+(document.body.innerText.match(/t = (\\d+) \\/ 1000/) || [0, -1])[1]"
"""JavaScript: the iteration t that the page's bandit-mode status shows (-1: none)."""
# agent, purple_circle, purple_square, beige_circle, beige_square, blue_circle, blue_square
LAYOUT = "22 27 88 18 72 81 11"
W = "w (purple_circle); beige_square gets 1 - w"
"""The one weight slider of two skills: the first skill's weight w."""


def start_lab_gui(argv: list[str]) -> tuple[subprocess.Popen, list[str]]:
    """A real `lab gui` process started with `argv`, and its output up to the line that gives
    its URL (the last line, if it got that far)."""
    process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    for line in process.stdout:
        lines.append(line)
        if line.startswith("lab gui: http://"):
            break
    return process, lines


@pytest.fixture(scope="module")
def browser():
    with chromium(CHROMIUM_FLAGS) as browser:
        yield browser


@pytest.fixture
def live(tmp_path):
    """A fresh `lab gui` in this process: oracle skills, a small truth, a recording path, its
    files directory `tmp_path`."""
    with skills.use_threads(1):
        session = Session("oracle", truth_layouts=100, max_steps=200, record=tmp_path / "gui.rrd")
        session.wait_for_skills()
        served = LiveGui(session, "127.0.0.1", free_ports(1)[0])
        yield served
        served.close()


def open_page(browser, url: str) -> Page:
    """A new browser context on `url` (the page's URL with its token), once the page shows."""
    assert "?token=" in url, url
    page = browser.new_context(viewport={"width": 1500, "height": 1000}).new_page()
    page.goto(url)
    expect(page.get_by_text("no episode finished yet")).to_be_visible(timeout=TIMEOUT_MS)
    return page


@pytest.fixture
def page(browser, live, request):
    page = open_page(browser, live.url)
    yield page
    SCREENSHOTS.mkdir(exist_ok=True)
    page.screenshot(path=SCREENSHOTS / f"{request.node.name}.png")
    page.context.close()


def control(page: Page, label: str):
    """The control a viser label names: its input, or a slider's thumb."""
    target = page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$")).first
    named = page.locator(f'[id="{target.get_attribute("for")}"]')
    thumb = named.locator('[role="slider"]')
    if thumb.count():
        return thumb
    return named if named.count() else target.locator("xpath=../../..").locator("input").first


def slide(page: Page, label: str, key: str) -> None:
    thumb = control(page, label)
    thumb.focus()
    thumb.press(key)


def click(page: Page, name: str) -> None:
    page.get_by_role("button", name=name, exact=True).click()


def choose(page: Page, label: str, option: str) -> None:
    control(page, label).click()
    page.get_by_role("option", name=option, exact=True).click()


def enter(page: Page, label: str, text: str, button: str) -> None:
    control(page, label).fill(text)
    click(page, button)


def sent(page: Page, label: str, text: str, handle: Any) -> None:
    """Type `text` in the field `label` and wait until the server's `handle` holds it: viser
    sends one GUI message per 50 ms and keeps only the newest, so a click right after two
    quick fills can replace the second one's update."""
    control(page, label).fill(text)
    end = time.monotonic() + TIMEOUT_MS / 1000
    while handle.value != text and time.monotonic() < end:
        time.sleep(0.02)
    assert handle.value == text, f"the server never got {label} = {text!r}"


def shows(page: Page, text: str) -> None:
    expect(page.locator("p").filter(has_text=text).first).to_be_visible(timeout=TIMEOUT_MS)


def test_the_mailbox_keeps_only_the_newest_value_and_counts_presses():
    mailbox = Mailbox()
    for value in np.linspace(0, 1, 50):
        mailbox.put("weight/0", float(value))
    mailbox.put("tau", 0.1)
    mailbox.put("weight/0", 0.25)
    mailbox.bump("step")
    mailbox.bump("step")
    assert mailbox.take() == {"tau": 0.1, "weight/0": 0.25, "step": 2}
    assert mailbox.take() == {}


def test_the_page_connects_and_tabs_agree_and_a_reload_resumes(browser, live, page):
    shows(page, "purple_circle, beige_square from oracle")
    assert page.locator("img").count() >= 3  # frame, value maps, HOO/arms panel
    other = open_page(browser, live.url)
    slide(page, W, "End")
    shows(page, "w = 1.00 on the simplex")
    shows(other, "w = 1.00 on the simplex")
    expect(control(other, W)).to_have_attribute("aria-valuenow", "1")
    other.reload()
    shows(other, "w = 1.00 on the simplex")
    np.testing.assert_array_equal(live.session.weights, [1.0, 0.0])
    other.context.close()


def test_w_1_collects_the_purple_circle_and_w_0_the_beige_square(live, page):
    choose(page, "at episode end", "pause")
    slide(page, "speed (steps/s)", "End")
    slide(page, W, "End")  # w = 1
    enter(page, "layout", LAYOUT, "Set layout")
    click(page, "Play")
    shows(page, "last episode 1: collected purple_circle")
    slide(page, W, "Home")  # w = 0
    shows(page, "(w = 0.00)")
    click(page, "Restart")
    click(page, "Play")
    shows(page, "last episode 2: collected beige_square")
    assert " ".join(map(str, live.session.layout)) == LAYOUT


def test_a_context_shows_the_bandits_and_the_oracles_weights(live, page, tmp_path):
    seed, truth = 4, live.session.truth
    preference = Preference("paper-contextual", seed)
    trained = bandits.make("linucb", seed=seed, alpha=1.0)
    rng = np.random.default_rng(0)
    for _ in range(60):
        x = preference.context(rng)
        w = trained.select(x)
        trained.update(w, truth.mean_return(w[0], preference.values(x), 0.1), x)
    state = tmp_path / "linucb.json"
    state.write_text(json.dumps(trained.state_dict()))
    shows(page, "bandit: none yet")
    upload(page, state)
    shows(page, "loaded linucb (t = 60) from linucb.json")
    shows(page, "bandit (linucb, loaded, t = 60)")
    before = control(page, "x[0:5]").input_value()
    click(page, "Draw random context")
    expect(control(page, "x[0:5]")).not_to_have_value(before, timeout=TIMEOUT_MS)
    x = live.session.context
    bandit_w = trained.best_weight(x)[0]
    oracle_w = truth.best(preference.values(x), 0.1).midpoint
    shows(page, f"w = {bandit_w:.2f} · oracle w*(x) = {oracle_w:.2f}")
    expect(control(page, "hidden seed")).to_have_value(str(seed))
    click(page, "Apply the bandit's weight")
    shows(page, f"w = {bandit_w:.2f} on the simplex")


def test_a_bandit_run_started_in_the_page_grows_its_plot_and_its_state_saves(live, page, tmp_path):
    page.get_by_role("tab", name="Bandit mode").click()
    enter(page, "parameters", "v1=0.5, rho=0.7", "Start")
    shows(page, "hoo (v1=0.5, rho=0.7), paper, seed 0")
    plot = page.locator(".uplot").filter(has_text="Algorithm 1").first
    page.wait_for_function(f"() => {SHOWN_T} >= 2", timeout=TIMEOUT_MS)
    early, t_early = plot.screenshot(), page.evaluate(f"() => {SHOWN_T}")
    page.wait_for_function(f"t => {SHOWN_T} >= t + 5", arg=t_early, timeout=TIMEOUT_MS)
    for _ in range(50):  # the plot redraws at most 5 times a second
        if plot.screenshot() != early:
            break
        page.wait_for_timeout(200)
    assert plot.screenshot() != early
    assert live.page.learning_plot.data[0].size >= t_early + 5
    click(page, "Stop run")
    shows(page, "stopped")
    # downloaded through the browser, and uploaded back as the context panel's bandit
    state = download(page, "the bandit's state (JSON)", tmp_path)
    assert state.name == f"{live.session.run.spec.name}-t{live.session.run.view.t}.json"
    assert json.loads(state.read_text()) == live.session.run.bandit.state_dict()
    iterations = download(page, "the run's w_t, R_t (CSV)", tmp_path).read_text().splitlines()
    assert iterations[0] == "t,w_purple_circle,w_beige_square,R"
    assert len(iterations) == 1 + live.session.run.view.t
    t, w, _, reward = (float(v) for v in iterations[-1].split(","))
    assert (t, w, reward) == (
        live.session.run.view.t,
        live.session.run.view.weights[-1, 0],
        live.session.run.view.rewards[-1],
    )
    upload(page, state)
    shows(page, f"Refused: {state.name} holds a hoo bandit; the context panel needs a contextual")


def download(page: Page, button: str, folder: Path) -> Path:
    """Press the Downloads panel's `button`; the file the browser got, saved in `folder`."""
    with page.expect_download(timeout=TIMEOUT_MS) as got:
        click(page, button)
    path = folder / got.value.suggested_filename
    got.value.save_as(path)
    return path


def upload(page: Page, path: Path) -> None:
    """Upload `path` with the Context panel's upload button, as a person picks a file."""
    with page.expect_file_chooser(timeout=TIMEOUT_MS) as chooser:
        click(page, "Upload a bandit state")
    chooser.value.set_files(path)


def test_the_plots_download_as_the_session_has_them(live, page, tmp_path):
    session = live.session
    rows = download(page, "mu(w) (CSV)", tmp_path).read_text().splitlines()
    assert rows[0] == "w_purple_circle,w_beige_square,mu,standard_error"
    table = np.array([[float(v) for v in row.split(",")] for row in rows[1:]])
    np.testing.assert_array_equal(table[:, :2], session.truth.weights)
    np.testing.assert_array_equal(table[:, 2], session.mu)
    picture = download(page, "value maps (PNG)", tmp_path)
    np.testing.assert_array_equal(np.asarray(Image.open(picture)), pictures.maps_picture(session))
    click(page, "the bandit's state (JSON)")  # no run yet: said so
    shows(page, "Refused: no bandit run's state to download: start one in Bandit mode")


def scalar_rows(path: Path, entity: str) -> int:
    batches = [c.to_record_batch() for c in RrdReader(path).stream().filter(content=entity)]
    return sum(b.num_rows for b in batches if "Scalars:scalars" in b.schema.names)


def test_record_writes_the_run_loops_entity_paths(live, page, tmp_path):
    page.get_by_role("tab", name="Bandit mode").click()
    click(page, "Start")
    expect(
        page.locator("p").filter(has_text=re.compile(r"t = [3-9]\d* / 1000")).first
    ).to_be_visible(timeout=TIMEOUT_MS)
    click(page, "Stop run")
    shows(page, "stopped")
    shows(page, f"recording: {tmp_path / 'gui.rrd'}")
    t = live.session.run.view.t
    path = tmp_path / "gui.rrd"
    paths = {chunk.entity_path for chunk in RrdReader(path).stream()}
    expected = {
        "/config",
        "/oracle/mean_reward",
        "/bandit/weight/purple_circle",
        "/bandit/weight/beige_square",
        "/bandit/reward",
        "/bandit/mean_reward",
        "/bandit/regret",
        "/bandit/hoo/tree",
        "/env/frame",
        "/env/action",
        "/q/purple_circle",
        "/q/beige_square",
        "/q/composed",
    }
    assert expected <= paths, expected - paths
    assert scalar_rows(path, "/bandit/reward") == t
    shows(page, f"t = {t} / 1000, stopped")


def test_a_bad_entry_is_refused_with_a_message(live, page):
    layout = live.session.layout.copy()
    enter(page, "layout", "0 1 2 3 4 5 6", "Set layout")
    shows(page, "Refused: layout [0, 1, 2, 3, 4, 5, 6] puts something on a wall")
    np.testing.assert_array_equal(live.session.layout, layout)
    enter(page, "x[0:5]", "7, abc", "Set x[0:5]")
    shows(page, "Refused: x[0:5] takes 1 to 5 numbers in [0, 5]")
    slide(page, W, "End")
    shows(page, "w = 1.00 on the simplex")
    control(page, "w typed").fill("1.5")
    shows(page, "Refused: w, the weight of purple_circle (beige_square gets 1 - w), takes a")
    shows(page, "in [0, 1], got '1.5'; it stays 1")
    expect(control(page, "w typed")).to_have_value("1.5")  # what was typed stays, refused
    expect(control(page, W)).to_have_attribute("aria-valuenow", "1")
    np.testing.assert_array_equal(live.session.weights, [1.0, 0.0])


def test_typed_numbers_are_used_as_typed_or_refused_and_stay_in_their_field(live, page):
    """Each case of the issue: a number box once turned 1e3 into 13, -1 into 0, 0 iterations
    into 1 (and started a run), abc into a blank that kept the old value."""
    session = live.session
    control(page, "tau").fill("1e3")
    shows(page, "tau = 1000 in use")
    assert session.tau == 1000.0
    control(page, "tau").fill("abc")
    shows(page, "Refused: tau takes a finite number > 0, got 'abc'; it stays 1000")
    expect(control(page, "tau")).to_have_value("abc")
    assert session.tau == 1000.0
    control(page, "step cost").fill("-1")
    shows(page, "Refused: the step cost takes a finite number >= 0, got '-1'; it stays 0.1")
    expect(control(page, "step cost")).to_have_value("-1")
    control(page, "v(purple_circle)").fill("2")  # another field's news: the refusal stays
    shows(page, "v(purple_circle) = 2 in use")
    shows(page, "Refused: the step cost takes a finite number >= 0, got '-1'")
    assert session.step_cost == 0.1 and session.values[0] == 2.0
    choose(page, "preset", "paper")  # sets the fields to the values in use: refusals go
    expect(control(page, "step cost")).to_have_value("0.1")
    expect(page.get_by_text("Refused: the step cost")).to_have_count(0)
    control(page, "hidden seed").fill("-1")
    shows(page, "Refused: the hidden seed takes a whole number in [0, 4294967295], got '-1'")
    assert session.pref_seed == 0
    page.get_by_role("tab", name="Bandit mode").click()
    bandit = live.page.bandit
    sent(page, "iterations", "0", bandit.iterations_input)
    click(page, "Start")
    shows(page, "Refused: iterations takes a whole number in [1, 100000000], got '0'; no run")
    sent(page, "iterations", "5", bandit.iterations_input)
    sent(page, "seed", "-1", bandit.run_seed_input)
    click(page, "Start")
    shows(page, "Refused: the run's seed takes a whole number in [0, 4294967295], got '-1'")
    assert session.run is None
    sent(page, "seed", "1e1", bandit.run_seed_input)
    click(page, "Start")
    shows(page, "seed 10: t = 5 / 5")
    assert session.run.spec.seed == 10 and session.run.iterations == 5
    boxes = page.locator(".mantine-Slider-root + .mantine-NumberInput-root")  # of sliders
    assert boxes.count() == 3  # w's, speed's, the 3-D board's
    for k in range(3):
        expect(boxes.nth(k)).to_be_hidden()


def test_ctrl_c_stops_a_real_lab_gui(browser, request):
    port = free_ports(1)[0]
    argv = [sys.executable, "-m", "lab", "gui", "--skills", "oracle", "--truth-layouts", "50"]
    process, lines = start_lab_gui([*argv, "--port", str(port)])
    try:
        url = lines[-1].split()[2]
        assert url.startswith("http://127.0.0.1:"), lines
        page = open_page(browser, url)
        SCREENSHOTS.mkdir(exist_ok=True)
        page.screenshot(path=SCREENSHOTS / f"{request.node.name}.png")
        process.send_signal(signal.SIGINT)
        output, _ = process.communicate(timeout=60)
        page.context.close()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 0, output
    assert "lab gui stopped." in output and "Traceback" not in output, output


def test_a_sweep_checkpoint_loads_as_the_context_panels_bandit(tmp_path):
    source = load_source("oracle")
    specs = [
        RunSpec("ucb", {}, 0, "paper"),
        RunSpec("linucb", {"alpha": 1.0}, 43, "paper-contextual"),
    ]
    runs = Runs(specs, source, Truth(source, n_layouts=50), max_steps=200)
    for _ in range(3):
        runs.step_all()
    checkpoint = tmp_path / "sweep-paper-oracle" / "checkpoints" / "all.json"
    checkpoint.parent.mkdir(parents=True)
    checkpoint.write_text(json.dumps(runs.state_dict()))
    session = Session("oracle", truth_layouts=50, max_steps=200)
    session.wait_for_skills()
    try:
        said = session.load_state(("all.json", checkpoint.read_bytes()))  # as uploaded
        assert said == f"loaded linucb (t = 3) from all.json, run {specs[1].name}"
        assert session.loaded.state_dict() == runs.bandits[1].state_dict()  # the first contextual
        assert session.pref_seed == 43 and session.context_bandit == "loaded"
        with pytest.raises(ValueError, match="not.json is not JSON"):
            session.load_state(("not.json", b"{"))
        with pytest.raises(ValueError, match="x.json: not a bandit state_dict: it has no 'format'"):
            session.load_state(("x.json", b'{"name": "linucb"}'))
    finally:
        session.close()


def lab_gui(*options: str) -> subprocess.Popen:
    """A real `lab gui` on the oracle skills and a free port, its output in one pipe."""
    argv = [sys.executable, "-m", "lab", "gui", "--skills", "oracle", "--truth-layouts", "20"]
    return subprocess.Popen(
        [*argv, "--port", str(free_ports(1)[0]), *options],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def refused_at_once(*options: str) -> str:
    """The one line a `lab gui` refusing its options prints (it must exit 2 at once)."""
    process = lab_gui(*options)
    output, _ = process.communicate(timeout=120)
    assert process.returncode == 2, output
    assert output.count("\n") == 1 and output.startswith("error: "), output
    return output


def test_record_is_claimed_at_start_up_new_and_writable(tmp_path):
    existing = tmp_path / "old.rrd"
    existing.write_bytes(b"a recording")
    said = refused_at_once("--record", str(existing))
    assert f"{existing} exists: --force overwrites it, or --record names another file" in said
    assert existing.read_bytes() == b"a recording"
    said = refused_at_once("--record", "/proc/x.rrd")
    assert "--record /proc/x.rrd cannot be written" in said
    said = refused_at_once("--record", str(existing / "x.rrd"))  # under a regular file
    assert f"--record {existing / 'x.rrd'} cannot be written: " in said
    assert sorted(path.name for path in tmp_path.iterdir()) == ["old.rrd"]


def test_a_second_lab_gui_on_the_same_record_is_refused(tmp_path):
    record = tmp_path / "same.rrd"
    first = lab_gui("--record", str(record))
    try:
        started = any(line.startswith("lab gui: http://") for line in first.stdout)
        assert started, "the first did not start"
        said = refused_at_once("--record", str(record))
        assert f"{record} is being written by another process (pid {first.pid})" in said
        first.send_signal(signal.SIGINT)
        output, _ = first.communicate(timeout=60)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    # 0, or killed by SIGINT if the signal fell in a dataclass being made (see conftest.STOPPED)
    assert first.returncode in (0, -signal.SIGINT) and "lab gui stopped." in output, output
    assert not record.exists() and not (tmp_path / "same.rrd.lock").exists()


def wait_until(done, what: str, seconds: float = 60) -> None:
    end = time.monotonic() + seconds
    while not done():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.05)


START = {"bandit": "ucb", "params": "", "seed": 0, "iterations": 2}


def test_later_runs_record_to_the_next_free_file_and_a_bad_one_is_refused_in_the_page(tmp_path):
    (tmp_path / "gui-2.rrd").write_bytes(b"kept")
    (tmp_path / "afile").write_text("a regular file")
    session = Session("oracle", truth_layouts=20, max_steps=200, record=tmp_path / "gui.rrd")
    session.wait_for_skills()
    try:
        recorded = []
        for _ in range(2):
            session.apply({"start_run": START})
            assert session.messages["bandit"] == "", session.messages
            wait_until(lambda: not session.run.going, "the run to end")
            recorded.append(session.run.record.name)
        assert recorded == ["gui.rrd", "gui-3.rrd"]
        assert (tmp_path / "gui-2.rrd").read_bytes() == b"kept"
        for bad in (tmp_path / "afile" / "x.rrd", Path("/proc/x.rrd")):
            session.record, session.runs_started = bad, 0
            session.apply({"start_run": START})
            assert session.messages["bandit"].startswith("Refused: "), session.messages
            assert str(bad) in session.messages["bandit"]
        assert session.runs_started == 0
        session.apply({"step": 1})  # the session goes on
        assert session.steps == 1
    finally:
        session.close()


def test_a_loop_that_fails_ends_with_its_failure_kept(live):
    live.page.mailbox.put("no such request")  # what no page sends: a KeyError escapes apply
    wait_until(lambda: not live.alive, "the loop to end")
    assert isinstance(live.failure, KeyError), live.failure


def test_lab_gui_compose_max_weighted_plays_and_scores_the_original_codes_rule(tmp_path):
    """`lab gui --compose max-weighted`: the watched agent, its truth and a run started in the
    page all compose by max_i w_i Q_i; the page names the rule as not Eq. 9."""
    session = Session("oracle", truth_layouts=200, max_steps=200, rule="max-weighted")
    session.wait_for_skills()
    eq9 = Session("oracle", truth_layouts=200, max_steps=200)
    eq9.wait_for_skills()
    try:
        session.apply({"weight/0": 0.3, "weight/1": 0.7})
        w = session.weights
        assert np.array_equal(session.composed, skills.max_weighted(session.maps, w))
        assert not np.array_equal(session.composed, skills.compose(session.maps, w, session.tau))
        assert session.truth.play.rule == "max-weighted"
        peaked, flat = session.mu, eq9.mu  # the paper preset's mu(w) on GRID
        assert peaked[50] - peaked[10] > 0.05 > abs(flat[50] - flat[10])
        low, high = pictures.curve_scales(peaked)["y"]["range"]  # the peak, not w = 0's loops
        assert peaked.max() - 0.35 < low < peaked[10] and high > peaked.max()
        assert pictures.curve_note(peaked, peaked.max()).startswith(" · below the plot: mu <")
        assert pictures.curve_note(flat, flat.max()) == ""
        session.apply({"start_run": START})
        wait_until(lambda: not session.run.going, "the run to end")
        assert session.run.runs.configs[0]["compose"] == "max-weighted"
    finally:
        session.close()
        eq9.close()


def test_the_page_is_served_before_the_truth_and_shows_its_progress(
    browser, tmp_path, monkeypatch, request
):
    """The truth over the layouts is computed in the background: the page shows its progress,
    refuses a run until it is ready, then shows the oracle's numbers."""
    held = threading.Event()
    request.addfinalizer(held.set)  # whatever fails, the loader thread goes on

    class HeldTruth(Truth):
        """The real truth, held back until the test lets it go (it takes a second or two now,
        and a click raced it)."""

        def tabulate(self, *args, **kwargs):
            held.wait(300)
            return super().tabulate(*args, **kwargs)

    monkeypatch.setattr("lab.gui.skills_panel.Truth", HeldTruth)
    with skills.use_threads(1):
        session = Session("oracle", truth_layouts=4000, max_steps=200)
        served = LiveGui(session, "127.0.0.1", free_ports(1)[0])
    try:
        assert session.truth is None  # served at once, not after the truth
        page = browser.new_context(viewport={"width": 1500, "height": 1000}).new_page()
        page.goto(served.url)
        shows(page, "loading skills 'oracle' and the oracle's truth over 4000 layouts: 0%")
        page.get_by_role("tab", name="Bandit mode").click()
        click(page, "Start")
        shows(page, "(start the run when they are ready)")
        assert session.run is None
        held.set()
        shows(page, "oracle: w* = ")  # the truth is ready: its numbers replace the progress
        assert session.truth is not None and session.truth.progress == 1.0
        skills_line = page.locator("p").filter(has_text="2 skills, in the order of their")
        expect(skills_line).not_to_contain_text("loading")
        page.context.close()
    finally:
        served.close()


def test_watch_its_episodes_replays_the_runs_latest_episode(live, page):
    """The Watch panel plays the run's latest episode (its layout at its w_t): under the same
    preference its return is the run's R_t."""
    page.get_by_role("tab", name="Bandit mode").click()
    control(page, "iterations").fill("6")
    click(page, "Start")
    shows(page, "t = 6 / 6, finished")
    click(page, "Watch its episodes")
    shows(page, "watching the run's episode t = 6")
    session, view = live.session, live.session.run.view
    np.testing.assert_array_equal(session.layout, view.layout)
    np.testing.assert_array_equal(session.weights, view.weights[-1])
    page.get_by_role("tab", name="Watch").click()
    expect(control(page, "at episode end")).to_have_value("the run's latest episode")
    slide(page, "speed (steps/s)", "End")
    expect(page.get_by_text(re.compile(r"last episode \d+: "))).to_be_visible()  # to its end
    assert session.last_episode.endswith(f"return {view.rewards[-1]:.2f}"), session.last_episode


def test_on_a_1280x720_screen_the_watch_controls_are_in_view(browser, live):
    page = browser.new_context(viewport={"width": 1280, "height": 720}).new_page()
    page.goto(live.url)
    try:
        expect(page.get_by_text("no episode finished yet")).to_be_visible(timeout=TIMEOUT_MS)
        SCREENSHOTS.mkdir(exist_ok=True)
        page.screenshot(path=SCREENSHOTS / "watch-1280x720.png")
        for name in ("Play", "Pause", "Step", "Restart", "New layout"):
            box = page.get_by_role("button", name=name, exact=True).bounding_box()
            assert box and box["y"] + box["height"] <= 720, (name, box)
        box = control(page, "speed (steps/s)").bounding_box()
        assert box and box["y"] + box["height"] <= 720, box
    finally:
        page.context.close()


def test_the_mu_plots_top_tick_label_is_drawn_whole(page):
    """uPlot draws its tick labels on a canvas: a clipped top label leaves its ink on the
    canvas's first rows, left of the plot."""
    plot = page.locator(".uplot").filter(has_text="mu(w)").first
    expect(plot).to_be_visible()
    page.wait_for_timeout(500)
    canvas = plot.locator("canvas").first
    shot = np.asarray(Image.open(io.BytesIO(canvas.screenshot())).convert("L"))
    assert shot[:3, :60].min() > 200, "ink at the top edge: the top tick label is cut"
    assert (shot[:40, :60] < 128).any(), "no top tick label at all"


def test_a_new_tab_is_not_greeted_by_old_news(browser, live, monkeypatch):
    """A refusal is said where it happened, for a while; a tab opened later does not get it."""
    monkeypatch.setattr("lab.gui.session.MESSAGE_SECONDS", 1.0)
    first = open_page(browser, live.url)
    try:
        enter(first, "layout", "0 1 2 3 4 5 6", "Set layout")
        shows(first, "Refused: layout [0, 1, 2, 3, 4, 5, 6] puts something on a wall")
        expect(first.get_by_text("Refused: layout")).to_have_count(0, timeout=TIMEOUT_MS)
        later = open_page(browser, live.url)
        later.wait_for_timeout(500)
        expect(later.get_by_text(re.compile("Refused: "))).to_have_count(0)
        later.context.close()
    finally:
        first.context.close()
