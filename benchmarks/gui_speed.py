"""How fast `lab gui` is, as a real browser sees it: frames/s of the live view, weight latency.

    python benchmarks/gui_speed.py [--skills shipped] [--seconds 5] [--changes 20]

Starts a fresh `lab gui` (a subprocess, on a free loopback port), opens it in Debian's chromium
(headless, driven by playwright; software WebGL, as there is no GPU here), sets the speed to
its maximum and presses Play. Then, inside the page, with the 3-D board following the agent at
its default rate (`lab.gui.watch_panel.BOARD_RATE`, 1 update/s) and again with it following
only when paused (0: each update of the 3-D scene costs a software render that the 2-D panels
wait behind):

1. frames/s: the steps the page shows a second (its status line's step count changes once a
   step, in the same batch as the step's frame and value maps), the steps it skipped (its count
   jumped: a frame the browser never showed), and the changes of the frame image's `src` and of
   the value maps' image a second, counted by MutationObservers over `--seconds`. An image
   changes on fewer steps than the count: a pickup leaves the frame as it was (the game draws
   the object until the episode ends) and the agent where it was. Goal: >= 30 frames/s at the
   top speed (60 steps/s: `lab.gui.watch_panel.MAX_SPEED`), with the value maps.
2. weight-change latency, while the agent plays: from the keydown on the slider of w (the
   purple circle's weight; Home / End in turn: w = 0.00 / 1.00) to the moment the page shows
   the agent's next action chosen at the new w ("next: east (w = 0.00)").
   That next action is the one the agent then takes. Goal: <= 100 ms, judged on the 90th
   percentile of `--changes` changes (median and max printed too).

The server and the browser share this machine's cores with whatever else runs on it: the
figures vary from run to run, and the machine's load average (1, 5, 15 minutes) is printed at
the start and the end beside them.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import socket
import statistics
import subprocess
import sys

from playwright.sync_api import Page, sync_playwright

from lab.gui.watch_panel import BOARD_RATE

FPS_GOAL = 30.0
LATENCY_GOAL_MS = 100.0
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-sync"]

COUNT_FRAMES = """([labels, ms]) => new Promise(resolve => {
  const images = labels.map(label => {
    const caption = [...document.querySelectorAll('p')].find(p => p.textContent.startsWith(label));
    return caption.parentElement.querySelector('img');
  });
  const counts = labels.map(() => 0);
  const observers = images.map((image, i) => {
    const observer = new MutationObserver(changes => { counts[i] += changes.length; });
    observer.observe(image, {attributes: true, attributeFilter: ['src']});
    return observer;
  });
  const shown = () => +((document.body.innerText.match(/step (\\d+) · took/) || [0, -1])[1]);
  let step = shown(), steps = 0, skipped = 0, first = null, last = null;
  const status = new MutationObserver(() => {
    const now = shown();
    if (now === step) return;
    if (now > step + 1) skipped += now - step - 1;
    [step, steps, last] = [now, steps + 1, performance.now()];
    if (first === null) first = last;
  });
  status.observe(document.body, {subtree: true, childList: true, characterData: true});
  setTimeout(() => {
    [...observers, status].forEach(o => o.disconnect());
    const rate = steps > 1 ? (steps - 1) * 1000 / (last - first) : 0;
    resolve([rate, skipped, ...counts.map(c => c * 1000 / ms)]);
  }, ms);
})"""

LATENCY_PROBE = """(target) => {
  window.__latency = new Promise(resolve => {
    let pressed = null;
    document.addEventListener('keydown', () => { pressed = performance.now(); },
                              {capture: true, once: true});
    const observer = new MutationObserver(changes => {
      if (pressed === null) return;
      if (changes.some(c => (c.target.textContent || '').includes(target))) {
        observer.disconnect();
        resolve(performance.now() - pressed);
      }
    });
    observer.observe(document.body, {subtree: true, childList: true, characterData: true});
  });
}"""


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def start_gui(skills: str) -> tuple[subprocess.Popen, str]:
    argv = [sys.executable, "-m", "lab", "gui", "--skills", skills, "--port", str(free_port())]
    process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    for line in process.stdout:
        if line.startswith("lab gui: http://"):
            return process, line.split()[2]
    raise RuntimeError(f"lab gui exited ({process.wait()}) before printing its URL")


def slider(page: Page, label: str):
    target = page.locator("label").filter(has_text=label).first.get_attribute("for")
    return page.locator(f'[id="{target}"] [role="slider"]')


def verdict(ok: bool) -> str:
    return "met" if ok else "MISSED"


def set_slider(page: Page, label: str, value: int) -> None:
    thumb = slider(page, label)
    thumb.focus()
    thumb.press("Home")
    for _ in range(value - int(thumb.get_attribute("aria-valuemin"))):
        thumb.press("ArrowRight")


def measure(page: Page, seconds: float, changes: int) -> tuple[list[float], list[float]]:
    """Over `seconds`: steps shown a second, steps skipped, frame and value maps images' changes
    a second; and the latencies of `changes` weight changes; all playing."""
    speed = slider(page, "speed (steps/s)")
    speed.focus()
    speed.press("End")
    page.get_by_role("button", name="Play", exact=True).click()
    page.locator("p").filter(has_text="playing").first.wait_for()
    page.wait_for_timeout(1000)
    counts = page.evaluate(COUNT_FRAMES, [["frame", "max_a Q: "], int(seconds * 1000)])
    weight = slider(page, "purple_circle")
    weight.focus()
    latencies = []
    for i in range(changes):  # Home (w = 0.00), End (w = 1.00), ...
        key, target = ("Home", "(w = 0.00)") if i % 2 == 0 else ("End", "(w = 1.00)")
        page.evaluate(LATENCY_PROBE, target)
        weight.press(key)
        latencies.append(page.evaluate("() => window.__latency"))
        page.wait_for_timeout(150)
    page.get_by_role("button", name="Pause", exact=True).click()
    return counts, latencies


def report(board: int, seconds: float, counts: list[float], latencies: list[float]) -> None:
    fps, skipped, frame_fps, maps_fps = counts
    ms = sorted(latencies)
    p90 = ms[min(len(ms) - 1, round(0.9 * (len(ms) - 1)))]
    print(f"  3-D board at {board} updates/s{' (the default)' if board == BOARD_RATE else ''}:")
    print(
        f"    live view: {fps:.1f} frames/s (steps shown), {skipped:.0f} skipped, over "
        f"{seconds:g} s; goal >= {FPS_GOAL:g} frames/s with the maps: {verdict(fps >= FPS_GOAL)}"
    )
    print(
        f"    images changed: frame {frame_fps:.1f}/s, value maps {maps_fps:.1f}/s (a pickup "
        "changes neither)"
    )
    print(
        f"    weight change -> next action shown: median {statistics.median(ms):.0f} ms, "
        f"p90 {p90:.0f} ms, max {ms[-1]:.0f} ms over {len(ms)} changes; goal <= "
        f"{LATENCY_GOAL_MS:g} ms (p90): {verdict(p90 <= LATENCY_GOAL_MS)}"
    )


def main() -> None:
    options = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    options.add_argument("--skills", default="shipped", help="shipped, oracle or a directory")
    options.add_argument("--seconds", type=float, default=5.0, help="how long to count frames")
    options.add_argument("--changes", type=int, default=20, help="weight changes to time")
    args = options.parse_args()
    load_at_start = os.getloadavg()
    process, url = start_gui(args.skills)
    results = []
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=shutil.which("chromium"), args=FLAGS
            )
            page = browser.new_page(viewport={"width": 1500, "height": 1000})
            page.goto(url)
            page.get_by_text("no episode finished yet").wait_for(timeout=60_000)
            for board in (BOARD_RATE, 0):
                set_slider(page, "3-D board (updates/s)", board)
                results.append((board, *measure(page, args.seconds, args.changes)))
            browser.close()
    finally:
        process.send_signal(signal.SIGINT)
        process.wait(timeout=60)
    load_at_end = os.getloadavg()
    print(f"lab gui --skills {args.skills}, chromium headless (software WebGL), speed at maximum")
    print(
        f"  load average (1, 5, 15 min) on {os.cpu_count()} cores: at the start "
        f"{', '.join(f'{x:.2f}' for x in load_at_start)}; at the end "
        f"{', '.join(f'{x:.2f}' for x in load_at_end)}"
    )
    for board, counts, latencies in results:
        report(board, args.seconds, counts, latencies)


if __name__ == "__main__":
    main()
