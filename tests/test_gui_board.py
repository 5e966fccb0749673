"""The 3-D board of `lab gui` as a real browser draws it: Debian's chromium with software WebGL
(SwiftShader), against a `Page` in this process whose loop the test runs itself, one iteration
at a time (what `lab.gui.server.LiveGui`'s loop does: take the requests, step, show), so that
what the board must show at each moment is known exactly.

The pixels are read off a screenshot (saved to `tests/screenshots/<test name>.png`) at the
points where the scene's 3-D points fall, projected through the browser's own camera.
"""

import io
import time
from pathlib import Path

import numpy as np
import pytest
import viser.transforms
from PIL import Image
from playwright.sync_api import Page as BrowserPage
from playwright.sync_api import expect
from servers import chromium, free_ports
from test_viewer_browser import CHROMIUM_FLAGS  # software WebGL: the scene renders, no GPU

import skills
from lab.env.game import AGENT_COLOUR, COLOURS, OBJECTS, SIZE, WALL, WALL_COLOUR
from lab.gui.page import LAYOUTS_A_SECOND, Page
from lab.gui.pictures import WALL_HEIGHT, Board
from lab.gui.session import Session

SCREENSHOTS = Path(__file__).parent / "screenshots"
TIMEOUT_S = 20.0
# agent, purple_circle, purple_square, beige_circle, beige_square, blue_circle, blue_square: the
# agent just south of the interior wall (6, 4), in front of its face that looks at the camera
LAYOUT = "74 27 88 18 72 81 11"
NEAR = 30
"""How far (in any of R, G, B) a lit face may fall from its colour."""
DARK = 70
"""A pixel whose R, G and B all lie below this is dark (the agent; the black of an unlit face)."""


@pytest.fixture(scope="module")
def browser():
    with chromium(CHROMIUM_FLAGS) as browser:
        yield browser


@pytest.fixture
def served():
    """A fresh page on the oracle skills and `LAYOUT`, paused; the test runs its loop."""
    with skills.use_threads(1):
        session = Session("oracle", truth_layouts=100, max_steps=200)
        session.wait_for_skills()
    session.set_layout(LAYOUT)
    page = Page(session, "127.0.0.1", free_ports(1)[0])
    yield session, page
    page.stop()
    session.close()


@pytest.fixture
def tab(browser, served, request):
    """The page in the browser, once it shows; its screenshot is saved at the end."""
    tab = browser.new_context(viewport={"width": 1200, "height": 800}).new_page()
    tab.goto(served[1].url)
    expect(tab.get_by_text("no episode finished yet")).to_be_visible(timeout=TIMEOUT_S * 1000)
    deadline = time.monotonic() + TIMEOUT_S
    while not camera_known(served[1]) and time.monotonic() < deadline:
        tab.wait_for_timeout(100)  # until the browser has told the server its camera
    yield tab
    SCREENSHOTS.mkdir(exist_ok=True)
    tab.screenshot(path=SCREENSHOTS / f"{request.node.name}.png")
    tab.context.close()


def camera_known(page: Page) -> bool:
    """Whether the page's one client has told the server its camera (and the canvas's size)."""
    clients = list(page.server.get_clients().values())
    return len(clients) == 1 and clients[0].camera.image_height > 0


def serve(session: Session, page: Page, button: str, tab: BrowserPage) -> None:
    """Press `button` in the browser, then one iteration of the loop: its request taken and
    applied, the page shown."""
    tab.get_by_role("button", name=button, exact=True).click()
    page.mailbox.wait(TIMEOUT_S)
    session.apply(page.mailbox.take())
    session.poll()
    page.show(session)


def pixels_at(tab: BrowserPage, page: Page, points: np.ndarray) -> np.ndarray:
    """The screenshot's colours [n, 3] where the scene's `points` [n, 3] show (each the median
    of the 3 x 3 pixels there), projected through the browser's camera."""
    (client,) = page.server.get_clients().values()
    camera = client.camera
    rotation = viser.transforms.SO3(np.asarray(camera.wxyz)).as_matrix()  # camera -> world
    local = (points - camera.position) @ rotation  # x right, y down, z forward (OpenCV)
    focal = camera.image_height / 2 / np.tan(camera.fov / 2)
    box = tab.locator("canvas").first.bounding_box()
    x = box["x"] + camera.image_width / 2 + focal * local[:, 0] / local[:, 2]
    y = box["y"] + camera.image_height / 2 + focal * local[:, 1] / local[:, 2]
    shot = np.asarray(Image.open(io.BytesIO(tab.screenshot())).convert("RGB"))
    rows = np.clip(y.astype(int), 1, shot.shape[0] - 2)  # a point off the page: its edge
    cols = np.clip(x.astype(int), 1, shot.shape[1] - 2)
    patches = [shot[r - 1 : r + 2, c - 1 : c + 2] for r, c in zip(rows, cols, strict=True)]
    return np.array([np.median(p.reshape(-1, 3), axis=0) for p in patches]).astype(int)


def rendered(tab: BrowserPage, page: Page, points: np.ndarray, colours: np.ndarray) -> np.ndarray:
    """The colours at `points` once they are all `NEAR` their `colours` (software WebGL
    renders a while after a change), or as they are after `TIMEOUT_S`."""
    deadline = time.monotonic() + TIMEOUT_S
    while True:
        seen = pixels_at(tab, page, points)
        if np.abs(seen - colours).max() <= NEAR or time.monotonic() > deadline:
            return seen
        tab.wait_for_timeout(250)


def visible_wall_faces(session: Session) -> np.ndarray:
    """The centres [n, 3] of the walls' faces that the default camera (south, above) sees and
    that nothing stands in front of: each wall's top, and its south face where the cell south
    of it is free and empty."""
    taken = {int(cell) for cell in session.layout}
    points = []
    for cell in np.flatnonzero(WALL.ravel()):
        row, col = divmod(int(cell), SIZE)
        x, y = Board.xy(int(cell))
        if cell - SIZE not in taken:  # the agent (above the walls) may stand north of it
            points.append((x, y, WALL_HEIGHT))
        if row == SIZE - 1 or not (WALL[row + 1, col] or cell + SIZE in taken):
            points.append((x, y - 0.5, WALL_HEIGHT / 2))
    return np.array(points)


def test_the_walls_show_the_wall_colour_and_the_agent_shows_apart_from_them(served, tab):
    session, page = served
    faces = visible_wall_faces(session)
    seen = rendered(tab, page, faces, np.array([WALL_COLOUR] * len(faces)))
    assert (seen.max(axis=1) >= DARK).all(), f"black wall faces: {faces[seen.max(axis=1) < DARK]}"
    off = np.abs(seen - WALL_COLOUR).max(axis=1)
    assert (off <= NEAR).all(), f"wall faces off {WALL_COLOUR}: {seen[off > NEAR]}"
    # the agent, where the scene has it: dark, and what lies around it (the wall's face behind
    # it, the wall's top, the floor) is not dark, so that it stands apart
    agent, radius = np.asarray(page.board.agent.position), page.board.agent.radius
    assert tuple(agent[:2]) == Board.xy(session.agent)
    angles = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    ring = 2 * radius * np.stack([np.cos(angles), np.zeros(16), np.sin(angles)], axis=1)
    centre, *around = pixels_at(tab, page, np.array([agent, *(agent + ring)]))
    assert np.abs(centre - AGENT_COLOUR).max() <= NEAR, f"the agent's pixel: {centre}"
    dark = [p.tolist() for p in around if max(p) < DARK]
    assert not dark, f"dark pixels around the agent, as dark as it: {dark}"


def test_a_new_layout_while_playing_shows_on_the_board_soon(served, tab):
    session, page = served
    serve(session, page, "Play", tab)
    assert session.playing and session.board_rate == 1
    session.tick()  # a step: the board follows it (its last update was long ago)
    page.show(session)
    serve(session, page, "New layout", tab)  # within the board's 1 s: a new layout comes
    time.sleep(1 / LAYOUTS_A_SECOND)  # as soon as a new layout may: the steps' rate waits 1 s
    page.show(session)
    assert " ".join(str(cell) for cell in session.layout) != LAYOUT
    # the scene (server side) holds the new layout
    for name, node, cell in zip(OBJECTS, page.board.objects, session.layout[1:], strict=True):
        assert tuple(node.position[:2]) == Board.xy(int(cell)), name
    assert tuple(page.board.agent.position[:2]) == Board.xy(session.agent)
    # and the browser draws it: where the new layout has each object (the top of a square, the
    # front of a circle), a colour nearest its own of the objects' colours (the client's tone
    # mapping shifts saturated colours: blue's most)
    tops = [0.62 if name.endswith("square") else 0.32 for name in OBJECTS]
    points = np.array(
        [(*Board.xy(int(c)), z) for c, z in zip(session.layout[1:], tops, strict=True)]
    )
    palette = np.array(list(COLOURS.values()))
    own = np.array([list(COLOURS).index(name.split("_")[0]) for name in OBJECTS])
    deadline = time.monotonic() + TIMEOUT_S
    while True:  # software WebGL renders a while after a change
        seen = pixels_at(tab, page, points)
        distance = np.abs(seen[:, None] - palette[None]).max(axis=2)
        nearest = distance.argmin(axis=1)
        drawn = (nearest == own) & (distance[np.arange(len(own)), own] <= 2 * NEAR)
        if drawn.all() or time.monotonic() > deadline:
            break
        tab.wait_for_timeout(250)
    assert drawn.all(), f"not drawn where the new layout has them: {np.array(OBJECTS)[~drawn]}"
