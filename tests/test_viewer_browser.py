"""The Rerun web viewer in a real browser: a short recording made by `lab run`, served by
`lab replay --web` on 127.0.0.1, opened in Debian's chromium (driven by playwright, WebGL drawn in
software by SwiftShader through ANGLE), shows its views: the game frame and the purple circle
skill's weight series, each in its own colour; a recording made without frames shows the series
and no game frame, which shows the frame check tells the two apart.

The viewer draws everything into one canvas, so the checks read the screenshots' pixels. Without
a GPU it takes tens of seconds to load a recording: the tests take a screenshot every few seconds
until what they look for shows, for up to two minutes. The browser reaches nothing beyond
127.0.0.1 (the page asks for web fonts, telemetry and release news; those requests are refused at
once). Each test saves its last screenshot, pass or fail, to `tests/screenshots/<test name>.png`
(the folder's contents are not committed). Nothing here measures time.
"""

from __future__ import annotations

import io
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
import pytest
from PIL import Image
from playwright.sync_api import Browser, Page, Route
from servers import chromium, free_ports

from lab.env.game import GROUND
from lab.record.palette import skill_colours

ROOT = Path(__file__).resolve().parents[1]
SCREENSHOTS = Path(__file__).parent / "screenshots"
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
"""Software WebGL (no --disable-gpu: the viewer needs WebGL); playwright gives the browser a
fresh profile of its own."""
VIEWPORT = {"width": 1280, "height": 800}
LOAD_SECONDS = 120
TASKS = ("purple_circle", "beige_square")
SERIES = skill_colours(TASKS)["purple_circle"]
"""The colour of the purple circle skill's weight series w_t (and its estimate's)."""
MIN_GROUND = 400
"""Pixels of the ground colour, in one compact region, that make a game frame shown (a frame
drawn on about a quarter of the game view gives tens of thousands)."""
MIN_SERIES = 200
"""Pixels of the series colour outside the game frame that make the series shown (its lines and
legend dots give over a thousand)."""


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    with chromium(CHROMIUM_FLAGS) as browser:
        yield browser


def record(path: Path, env: dict[str, str], *options: str) -> Path:
    """A short real run of Algorithm 1 (oracle skills, 20 iterations) recorded to `path`."""
    argv = [sys.executable, "-m", "lab", "run", "--skills", "oracle", "--tasks", ",".join(TASKS)]
    argv += ["--iterations", "20", "--truth-layouts", "20", "--max-steps", "50"]
    argv += ["--out", str(path), "--no-progress", *options]
    done = subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and path.is_file(), done.stdout + done.stderr
    return path


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@contextmanager
def web_viewer(recording: Path, env: dict[str, str], log: Path) -> Iterator[str]:
    """A real `lab replay --web` on free ports serving `recording`: the URL it prints. Stopped
    by Ctrl-C (SIGINT) on the way out, the Rerun viewer it started with it, whatever happened."""
    port, grpc_port = free_ports(2)
    argv = [sys.executable, "-m", "lab", "replay", str(recording), "--web"]
    argv += ["--port", str(port), "--grpc-port", str(grpc_port)]
    with log.open("w") as stderr:
        child = subprocess.Popen(
            argv,
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=stderr,
            text=True,
            start_new_session=True,  # replay and the viewer in a process group of their own
        )
    viewer = None
    try:
        line = child.stdout.readline()
        shown = re.fullmatch(r"Rerun web viewer \(pid (\d+)\): (http://127\.0\.0\.1:\S+)\n", line)
        assert shown, (line, log.read_text())
        viewer = int(shown[1])
        yield shown[2]
    finally:
        if child.poll() is None:
            child.send_signal(signal.SIGINT)
        try:
            child.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(child.pid, signal.SIGKILL)
            child.wait()
        if viewer is not None and alive(viewer) and os.getpgid(viewer) == child.pid:
            os.kill(viewer, signal.SIGKILL)  # replay failed to stop it: not left running
            raise AssertionError(f"the Rerun viewer (pid {viewer}) outlived lab replay")


def loopback_only(route: Route) -> None:
    if urlsplit(route.request.url).hostname == "127.0.0.1":
        route.continue_()
    else:
        route.abort()


class Viewer:
    """The viewer's page in a fresh browser context, and its screenshots, the last one kept."""

    def __init__(self, page: Page, screenshot: Path) -> None:
        self.page = page
        self.screenshot = screenshot
        self.shots = 0

    def shot(self) -> np.ndarray:
        """A screenshot (saved over the test's last one) as RGB pixels [height, width, 3]."""
        png = self.page.screenshot()
        SCREENSHOTS.mkdir(exist_ok=True)
        self.screenshot.write_bytes(png)
        self.shots += 1
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))

    def watch(self, shows: Callable[[np.ndarray], bool]) -> np.ndarray:
        """Screenshots until one `shows` what is looked for, or LOAD_SECONDS have passed: the
        last one."""
        end = time.monotonic() + LOAD_SECONDS
        while not shows(pixels := self.shot()) and time.monotonic() < end:
            self.page.wait_for_timeout(2_000)
        return pixels


@pytest.fixture
def open_viewer(
    browser: Browser, rerun_env: dict[str, str], tmp_path: Path, request: pytest.FixtureRequest
) -> Iterator[Callable[[Path], Viewer]]:
    """Opens a recording: `lab replay --web` serving it, and a page on the viewer. On the way
    out, a screenshot if none was taken, the page closed and the viewer stopped."""
    with ExitStack() as stack:

        def open_(recording: Path) -> Viewer:
            url = stack.enter_context(web_viewer(recording, rerun_env, tmp_path / "replay.log"))
            context = browser.new_context(viewport=VIEWPORT, color_scheme="light")
            stack.callback(context.close)
            context.route("**/*", loopback_only)
            viewer = Viewer(context.new_page(), SCREENSHOTS / f"{request.node.name}.png")
            stack.callback(lambda: viewer.shots or viewer.shot())
            viewer.page.goto(url)
            return viewer

        yield open_


def ground(pixels: np.ndarray) -> tuple[int, tuple[slice, slice] | None]:
    """The pixels of exactly the game's ground colour, if they fill at least half their bounding
    box (the board: ground between its walls and objects), and that box; else 0 and None."""
    ys, xs = np.nonzero(np.all(pixels == GROUND, axis=-1))
    if ys.size == 0:
        return 0, None
    box = (slice(ys.min(), ys.max() + 1), slice(xs.min(), xs.max() + 1))
    area = (box[0].stop - box[0].start) * (box[1].stop - box[1].start)
    return (ys.size, box) if ys.size >= area / 2 else (0, None)


def series(pixels: np.ndarray) -> int:
    """The pixels of the purple circle's series drawn over a plot's white background, outside
    the game frame: SERIES, or its anti-aliased edge, at least 70% of the way from white to it.
    The frame's own purple objects (the same colour) are left out: the board's box, widened by
    a third on each side for its walls."""
    white = np.array([255.0, 255.0, 255.0])
    towards = np.asarray(SERIES, dtype=float) - white
    offset = pixels.astype(float) - white
    alpha = offset @ towards / (towards @ towards)
    off_line = np.linalg.norm(offset - alpha[..., None] * towards, axis=-1)
    drawn = (alpha >= 0.7) & (alpha <= 1.02) & (off_line < 6)
    _, box = ground(pixels)
    if box is not None:
        pad_y = (box[0].stop - box[0].start) // 3
        pad_x = (box[1].stop - box[1].start) // 3
        drawn[
            max(box[0].start - pad_y, 0) : box[0].stop + pad_y,
            max(box[1].start - pad_x, 0) : box[1].stop + pad_x,
        ] = False
    return int(drawn.sum())


@pytest.mark.slow
def test_the_web_viewer_shows_a_runs_game_frame_and_its_weight_series(
    open_viewer: Callable[[Path], Viewer], rerun_env: dict[str, str], tmp_path: Path
) -> None:
    viewer = open_viewer(record(tmp_path / "run.rrd", rerun_env))
    pixels = viewer.watch(lambda p: ground(p)[0] >= MIN_GROUND and series(p) >= MIN_SERIES)
    assert ground(pixels)[0] >= MIN_GROUND, f"no game frame shown: see {viewer.screenshot}"
    assert series(pixels) >= MIN_SERIES, f"no purple_circle series shown: see {viewer.screenshot}"


@pytest.mark.slow
def test_a_recording_without_frames_shows_its_series_and_no_game_frame(
    open_viewer: Callable[[Path], Viewer], rerun_env: dict[str, str], tmp_path: Path
) -> None:
    viewer = open_viewer(record(tmp_path / "no-frames.rrd", rerun_env, "--frames-every", "0"))
    loaded = viewer.watch(lambda p: series(p) >= MIN_SERIES)
    assert series(loaded) >= MIN_SERIES, f"no purple_circle series shown: see {viewer.screenshot}"
    viewer.page.wait_for_timeout(2_000)
    later = viewer.shot()  # all of the file in view by now: the frame would be in the first
    for pixels in (loaded, later):
        assert not np.all(pixels == GROUND, axis=-1).any(), f"ground shown: {viewer.screenshot}"
    assert series(later) >= MIN_SERIES
