"""`lab gui --tasks`: the page composes any two to six of the six skills, in a real browser
(Debian's chromium via playwright, as tests/test_gui.py drives it) against a real `lab gui`
process or a fresh server in this process, on the oracle skills.

Three skills: a slider each, the weight vector and mu beside them, the oracle's best weight
vector with its ties and the grid's best five, bandit runs made for three skills (and a bandit
that refuses them saying so while the page goes on). Two skills: one slider, the first skill's
w. Six: six sliders, the value maps in rows. Each browser test saves a screenshot to
`tests/screenshots/<test name>.png`, pass or fail.
"""

import re
import sys

import numpy as np
import pytest
from playwright.sync_api import Page, expect
from servers import free_ports
from test_gui import (
    SCREENSHOTS,
    TIMEOUT_MS,
    browser,
    click,
    control,
    enter,
    open_page,
    shows,
    slide,
    start_lab_gui,
)

import skills
from lab.env.game import OBJECTS
from lab.gui.server import LiveGui
from lab.gui.session import Session
from lab.loop.preferences import Preference
from lab.loop.sources import load_source
from lab.loop.truth import Truth

__all__ = ["browser"]  # the browser fixture, shared with test_gui

THREE = ("purple_circle", "beige_square", "blue_circle")
SIX = OBJECTS
LAYOUTS = 300
TWO_LABEL = "w (purple_circle); beige_square gets 1 - w"
SHOWN_T = "+(document.body.innerText.match(/t = (\\d+) \\/ 100000/) || [0, -1])[1]"
"""JavaScript: the iteration t that the page's bandit-mode status shows (-1: none)."""


def weight_sliders(page: Page, names: tuple[str, ...]) -> list:
    """The thumbs of the sliders labelled with a skill's name exactly."""
    labels = page.locator("label").filter(has_text=re.compile(f"^({'|'.join(names)})$"))
    return [control(page, labels.nth(i).inner_text()) for i in range(labels.count())]


def said(page: Page, text: str) -> None:
    """`text` is shown in a paragraph or a list's item."""
    expect(page.locator("p, li").filter(has_text=text).first).to_be_visible(timeout=TIMEOUT_MS)


def paragraph(page: Page, pattern: str) -> str:
    """The text of the first paragraph or list item that matches `pattern` (a regular
    expression)."""
    found = page.locator("p, li").filter(has_text=re.compile(pattern)).first
    expect(found).to_be_visible(timeout=TIMEOUT_MS)
    return found.inner_text()


class Screenshot:
    """The page (set `page`) saved once, tall enough to show the panels unscrolled: by `take`,
    before its server closes, or as the test ends, pass or fail."""

    def __init__(self, name: str) -> None:
        self.name, self.page = name, None

    def take(self) -> None:
        if self.page is None:
            return
        page, self.page = self.page, None
        SCREENSHOTS.mkdir(exist_ok=True)
        page.set_viewport_size({"width": 1500, "height": 1500})
        page.wait_for_timeout(500)
        page.screenshot(path=SCREENSHOTS / f"{self.name}.png")
        page.context.close()


@pytest.fixture
def screenshot(request):
    shot = Screenshot(request.node.name)
    yield shot
    shot.take()


@pytest.fixture
def lab_gui_three(tmp_path):
    """A real `lab gui --skills oracle --tasks purple_circle,beige_square,blue_circle
    --truth-layouts 300`: its URL, once it serves."""
    argv = [sys.executable, "-m", "lab", "gui", "--skills", "oracle", "--tasks", ",".join(THREE)]
    argv += [
        "--truth-layouts",
        str(LAYOUTS),
        "--port",
        str(free_ports(1)[0]),
    ]
    process, lines = start_lab_gui(argv)
    try:
        assert lines and lines[-1].startswith("lab gui: http://"), "".join(lines)
        assert "(purple_circle, beige_square, blue_circle)" in lines[0], lines[0]
        yield lines[-1].split()[2]
    finally:
        process.terminate()
        process.wait(timeout=60)


def in_process(tmp_path, tasks: tuple[str, ...], layouts: int = LAYOUTS) -> LiveGui:
    with skills.use_threads(1):
        session = Session("oracle", layouts, max_steps=200, tasks=tasks)
        session.wait_for_skills()
        return LiveGui(session, "127.0.0.1", free_ports(1)[0])


def test_three_skills_a_slider_each_their_weights_mu_and_the_best(
    browser, lab_gui_three, screenshot
):
    page = screenshot.page = open_page(browser, lab_gui_three)
    shows(page, "3 skills, in the order of their weights: purple_circle, beige_square, blue_circle")
    shows(page, "from oracle, tau 0.05")
    assert len(weight_sliders(page, THREE)) == 3
    expect(page.get_by_text(TWO_LABEL)).to_have_count(0)
    shows(page, "w = (0.33, 0.33, 0.33) on the simplex")
    before = paragraph(page, r"your w = \(0\.33, 0\.33, 0\.33\): mu = ")
    # the oracle's best weight vector, its ties, the grid's best five
    truth = Truth(load_source("oracle", None, THREE), LAYOUTS, 1000)
    paper = Preference("paper", 0)
    best = truth.best(paper.values(), paper.step_cost)
    centre = ", ".join(f"{v:.2f}" for v in best.centre)
    said(page, f"best w* = ({centre}): mu(w*) = ")
    said(page, f"{len(best.tied)} of the 66 grid weights (step 0.1) tie with the best")
    table = page.locator("table").filter(has_text="tied").first
    expect(table.locator("tbody tr")).to_have_count(5)
    mu = truth.curve(paper.values(), paper.step_cost)
    expect(table.locator("tbody tr").first).to_contain_text(f"{mu.max():.4f}")
    assert "[" not in before and "w* = 0." not in page.inner_text("body")  # no 1-D w* for three
    # moving one slider changes the weight vector and mu
    slide(page, "blue_circle", "Home")
    shows(page, "w = (0.50, 0.50, 0.00) on the simplex")
    after = paragraph(page, r"your w = \(0\.50, 0\.50, 0\.00\): mu = ")
    w = np.array([0.5, 0.5, 0.0])
    assert f"mu = {truth.mean_return(w, paper.values(), paper.step_cost):.4f}" in after
    assert after.split("mu = ")[1] != before.split("mu = ")[1]
    shows(page, "(w = (0.50, 0.50, 0.00))")  # the watched agent plays them
    # no slider has a number box of its own (it would turn 1.5 into 1 and send both)
    boxes = page.locator(".mantine-Slider-root + .mantine-NumberInput-root")
    expect(boxes).to_have_count(5)  # three weights', speed's, the 3-D board's
    for k in range(5):
        expect(boxes.nth(k)).to_be_hidden()


def test_a_bandit_run_over_three_skills_starts_advances_and_a_refusal_is_shown(
    browser, tmp_path, screenshot
):
    live = in_process(tmp_path, THREE)
    try:
        page = screenshot.page = open_page(browser, live.url)
        page.get_by_role("tab", name="Bandit mode").click()
        control(page, "algorithm").click()
        page.get_by_role("option", name="ucb", exact=True).click()
        control(page, "iterations").fill("100000")  # going until stopped
        click(page, "Start")
        shows(page, "ucb (alpha=1.41421), paper, seed 0")
        page.wait_for_function(f"() => {SHOWN_T} >= 3", timeout=TIMEOUT_MS)
        assert live.session.run.bandit.n_skills == 3
        plot = live.page.learning_plot
        assert len(plot.data) == 1 + 3 + 3  # t, a weight a skill, R_t, mean R, mu*
        best = live.session.truth.best_mean_reward(Preference("paper", 0).values(), 0.1)
        assert plot.data[-1][0] == best == live.session.run_best
        assert plot.data[0].size >= 3
        chosen = np.array(plot.data[1:4]).T  # each iteration's weights, on the simplex
        np.testing.assert_allclose(chosen.sum(axis=1), 1.0)
        shows(page, "the most played of 66 arms")
        shows(page, "· last w (")
        expect(page.locator(".uplot").filter(has_text="w(blue_circle)")).to_have_count(1)
        page.wait_for_function(f"() => {SHOWN_T} >= 6", timeout=TIMEOUT_MS)
        click(page, "Stop run")
        shows(page, "stopped")
        # a bandit that cannot take three skills: its message, and the page goes on
        enter(page, "parameters", "arms=[[0.5, 0.5]]", "Start")
        shows(page, "Refused: arms have 2 weights each but n_skills is 3")
        control(page, "algorithm").click()
        page.get_by_role("option", name="zooming", exact=True).click()
        click(page, "Start")  # zooming over three skills: runs, or says why not
        said = "/zooming \\(|Refused: .*zooming|zooming cannot run/"
        page.wait_for_function(f"() => {said}.test(document.body.innerText)", timeout=TIMEOUT_MS)
        assert live.alive, live.failure
        page.get_by_role("tab", name="Watch").click()
        click(page, "Step")
        shows(page, "step 1 ·")
        assert live.alive, live.failure
        page.get_by_role("tab", name="Bandit mode").click()
    finally:
        screenshot.take()
        live.close()


def test_two_skills_take_one_slider_the_first_skills_w(browser, tmp_path, screenshot):
    live = in_process(tmp_path, ("purple_circle", "beige_square"), layouts=100)
    try:
        page = screenshot.page = open_page(browser, live.url)
        assert weight_sliders(page, ("purple_circle", "beige_square")) == []
        thumb = control(page, TWO_LABEL)
        expect(thumb).to_have_count(1)
        expect(thumb).to_have_attribute("aria-valuenow", "0.5")
        shows(page, "w = 0.50 on the simplex: purple_circle w = 0.50, beige_square 1 - w = 0.50")
        slide(page, TWO_LABEL, "End")
        shows(page, "w = 1.00 on the simplex")
        np.testing.assert_array_equal(live.session.weights, [1.0, 0.0])
        mu = live.session.mu[-1]  # w = 1 is the grid's last
        shows(page, f"your w = 1.00: mu = {mu:.4f} ± ")
        expect(page.locator(".uplot").filter(has_text="mu(w)")).to_have_count(1)
        control(page, "w typed").fill("-0.2")
        shows(page, "Refused: w, the weight of purple_circle (beige_square gets 1 - w), takes")
        shows(page, "got '-0.2'; it stays 1")
        control(page, "w typed").fill("0.25")
        expect(thumb).to_have_attribute("aria-valuenow", "0.25")  # the slider follows
        np.testing.assert_array_equal(live.session.weights, [0.25, 0.75])
        control(page, "w typed").fill("-0.2")
        shows(page, "got '-0.2'; it stays 0.25")
        np.testing.assert_array_equal(live.session.weights, [0.25, 0.75])
        expect(thumb).to_have_attribute("aria-valuenow", "0.25")
    finally:
        screenshot.take()
        live.close()


def test_six_skills_six_sliders_and_the_maps_in_rows(browser, tmp_path, screenshot):
    live = in_process(tmp_path, SIX, layouts=100)
    try:
        page = screenshot.page = open_page(browser, live.url)
        assert len(weight_sliders(page, SIX)) == 6
        shows(page, "6 skills, in the order of their weights: " + ", ".join(SIX))
        shows(page, "w = (0.17, 0.17, 0.17, 0.17, 0.17, 0.17) on the simplex")
        said(page, "of the 3003 grid weights")
        slide(page, "purple_square", "Home")
        shows(page, "w = (0.20, 0.00, 0.20, 0.20, 0.20, 0.20) on the simplex")
        expect(
            page.get_by_text("max_a Q: composed | purple_circle | purple_square")
        ).to_be_visible()
        maps = live.page.maps_image.image
        assert maps.shape[:2] == (2 * 80 + 4, 4 * 80 + 3 * 4)  # seven 80-pixel maps: two rows
    finally:
        screenshot.take()
        live.close()


def test_the_oracles_mu_at_weights_off_the_grid_is_exact(tmp_path):
    session = Session("oracle", LAYOUTS, max_steps=200, tasks=THREE)
    session.wait_for_skills()
    try:
        session.apply({"weight/0": 0.9, "weight/1": 0.25})  # (0.9, 0.25, 1) over their sum
        w = session.weights
        assert not (np.abs(session.truth.weights - w).max(axis=1) < 1e-9).any()
        mu, se = session.oracle_at(w)
        assert mu == pytest.approx(
            session.truth.mean_return(w, session.values, session.step_cost), abs=1e-12
        )
        returns = session.truth.per_layout(w) @ np.append(
            session.values + session.step_cost, -session.step_cost
        )
        assert se == pytest.approx(returns.std(ddof=1) / np.sqrt(LAYOUTS))
        on_grid = session.truth.weights[7]
        assert session.oracle_at(on_grid) == (session.mu[7], session.mu_se[7])
        session.apply({"weight/2": 2.0})
        assert session.messages["weights"].startswith("Refused: the weight of blue_circle")
        assert np.array_equal(session.weights, w)
    finally:
        session.close()
