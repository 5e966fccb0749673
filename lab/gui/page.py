"""The page of `lab gui` (viser 1.1): its controls, the live images and plots, the 3-D board.

`Page` builds everything once. A control's callback only puts the newest value into the page's
`lab.gui.Mailbox`, and only for a person's edit: a value the loop shows (`show`) fires no
request back. Every tab sees the one server-side state, so several tabs stay consistent and a
browser that reconnects gets the page as it is now.

Left: Skills, Manual weights, Preferences, Context. Right: Watch (the frame, scaled up by the
browser pixel for pixel; the composed and per-skill value maps max_a Q(s, a) of the layout, the
agent's cell outlined; the action, step count, return) and Bandit mode (w_t, R_t, the running
mean; HOO's tree or the arms' selection counts). Centre: the board in 3-D, the composed values
on its floor; it follows the agent a few times a second while playing (each update of the
scene costs the browser a 3-D render, dear where WebGL runs in software), at once when paused.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import viser
import viser.uplot

import bandits
from lab.game import ACTION_NAMES, AGENT_COLOUR, COLOURS, OBJECTS, SIZE, WALL, WALL_COLOUR
from lab.gui import (
    AT_END,
    CONTEXT_PRESETS,
    LEADING,
    MAX_BOARD_RATE,
    MAX_SPEED,
    PREFERENCE_PRESETS,
    Mailbox,
    RunView,
    Session,
)
from lab.recording import MAP_SCALE, value_map_image
from lab.run import BANDIT_PARAMETERS
from lab.truth import GRID

GAP = 4  # pixels between the value maps
PLOT_EVERY_S = 0.2  # the bandit's plots refresh at most this often
PICK_PRESET = "(pick a preset)"
# The panels' images (viser gives them an inline max-width) fill their panel's width, scaled
# nearest-neighbour: the frame and the maps are sent at their own size, and show crisp and large.
CSS = '<style>img[style*="max-width"] { width: 100%; image-rendering: pixelated; }</style>'

if importlib.util.find_spec("cv2") is None:
    # viser tries `import cv2` before each image it encodes (falling back to imageio); an import
    # that fails is searched for again every time, half a millisecond a frame. None in
    # sys.modules makes it fail at once, as it would anyway.
    sys.modules["cv2"] = None


def default_params(bandit: str) -> str:
    """The `name=value, ...` text of a bandit's parameters at their defaults."""
    defaults = bandits.defaults(bandit)
    return ", ".join(f"{p}={defaults[p]:g}" for p in defaults if p in BANDIT_PARAMETERS)


def shade(level: np.ndarray) -> np.ndarray:
    """RGB uint8 of levels in [0, 1]: blue low, yellow high (the value maps' palette)."""
    level = np.clip(level, 0.0, 1.0)[..., None]
    return (np.array([0, 40, 255]) * (1 - level) + np.array([255, 200, 0]) * level).astype(np.uint8)


def maps_image(session: Session) -> np.ndarray:
    """The composed and per-skill value maps side by side, the agent's cell outlined."""
    maps = [session.composed.max(axis=-1), *session.maps.max(axis=-1)]
    low, high = min(float(m.min()) for m in maps), max(float(m.max()) for m in maps)
    row, col = divmod(session.agent, SIZE)
    tiles = []
    for values in maps:
        tile = value_map_image(values, low, high)
        cell = tile[
            row * MAP_SCALE : (row + 1) * MAP_SCALE, col * MAP_SCALE : (col + 1) * MAP_SCALE
        ]
        cell[[0, -1], :] = cell[:, [0, -1]] = AGENT_COLOUR
        tiles += [tile, np.full((tile.shape[0], GAP, 3), 255, dtype=np.uint8)]
    return np.concatenate(tiles[:-1], axis=1)


def tree_image(info: dict[str, np.ndarray], width: int = 300) -> np.ndarray:
    """HOO's nodes as bars: the w interval across, depth down, shaded by mean (grey: unplayed)."""
    depth = info["depth"]
    rows = int(depth.max()) + 1
    height = max(3, min(14, 240 // rows))
    image = np.full((rows * height, width, 3), 250, dtype=np.uint8)
    mean = info["mean"]
    played = np.isfinite(mean)
    low, high = (mean[played].min(), mean[played].max()) if played.any() else (0.0, 1.0)
    colours = shade((np.nan_to_num(mean) - low) / max(high - low, 1e-9))
    colours[~played] = 200
    for lo, hi, d, colour in zip(info["lo"][:, 0], info["hi"][:, 0], depth, colours, strict=True):
        x0, x1 = int(lo * width), max(int(lo * width) + 1, int(hi * width) - 1)
        image[d * height : (d + 1) * height - 1, x0:x1] = colour
    return image


def arms_image(
    w: np.ndarray, counts: np.ndarray, width: int = 300, height: int = 100
) -> np.ndarray:
    """Selection counts as bars at each arm's weight w."""
    image = np.full((height, width, 3), 250, dtype=np.uint8)
    tall = (height - 1) * counts / max(int(counts.max()), 1)
    for x, h in zip(np.clip((w * (width - 3)).astype(int), 0, width - 3), tall, strict=True):
        image[height - round(float(h)) :, x : x + 3] = (60, 90, 200)
    return image


class Page:
    """The viser server and its page; `show` pushes what the session changed."""

    def __init__(self, session: Session, host: str, port: int) -> None:
        self.mailbox = Mailbox()
        self.server = viser.ViserServer(
            host=host, port=port, label="composition lab", verbose=False
        )
        shown_host = f"[{host}]" if ":" in host else host
        self.url = f"http://{shown_host}:{self.server.get_port()}"
        self.names = session.source.names
        gui = self.server.gui
        gui.configure_theme(show_share_button=False)
        gui.add_html(CSS)
        gui.main_panel.dock_left()
        self._messages: dict[str, Any] = {}
        self._controls(session)
        panel = gui.add_panel()
        with panel.add_tab("Watch"):
            self._watch(session)
        with panel.add_tab("Bandit mode"):
            self._bandit_mode()
        panel.dock_right()
        panel.set_width(340)
        self.board = Board(self.server)
        self._board_at, self._board_floor, self._board_due = 0.0, False, False
        self._plotted = 0.0
        self._run_shown: tuple[RunView, str] | None = None
        session.changed |= {"skills", "weights", "curve", "context", "layout", "frame", "maps"}
        session.changed |= {"status", "messages", "sliders", "prefs", "context_controls"}
        self.show(session)

    # -- building ----------------------------------------------------------------------------

    def _edit(self, handle: Any, key: str, value: Callable[[Any], Any] | None = None) -> None:
        """On a person's edit of `handle`, put its newest value (or `value(handle)`) under key."""

        def edited(event: viser.GuiEvent) -> None:
            if event.client is not None:  # not a value the loop set
                self.mailbox.put(key, value(handle) if value else handle.value)

        handle.on_update(edited)

    def _button(self, label: str, key: str, value: Callable[[], Any] = lambda: True) -> Any:
        button = self.server.gui.add_button(label)
        button.on_click(lambda _: self.mailbox.put(key, value()))
        return button

    def _message(self, section: str) -> None:
        self._messages[section] = self.server.gui.add_markdown("")

    def _controls(self, session: Session) -> None:
        gui = self.server.gui
        with gui.add_folder("Skills"):
            self.skills_md = gui.add_markdown("")
            self.skills_spec = gui.add_text(
                "skills", session.skills_spec, hint="shipped, oracle or DIR"
            )
            self._button("Load skills", "skills", lambda: self.skills_spec.value)
            self._message("skills")
        with gui.add_folder("Manual weights"):
            self.sliders = []
            for i, name in enumerate(self.names):
                slider = gui.add_slider(name, 0.0, 1.0, 0.01, float(session.raw_weights[i]))
                self._edit(slider, f"weight/{i}")
                self.sliders.append(slider)
            self.tau = gui.add_number("tau", session.tau, min=0.0, step=0.005)
            self._edit(self.tau, "tau")
            self.weights_md = gui.add_markdown("")
            self._message("weights")
        with gui.add_folder("Preferences"):
            self.preset = gui.add_dropdown(
                "preset", PREFERENCE_PRESETS, initial_value=session.preset
            )
            self._edit(self.preset, "preset")
            self.values = []
            for k, name in enumerate(OBJECTS):
                number = gui.add_number(f"v({name})", float(session.values[k]), step=0.1)
                self._edit(number, f"value/{k}")
                self.values.append(number)
            self.step_cost = gui.add_number("step cost", session.step_cost, min=0.0, step=0.01)
            self._edit(self.step_cost, "step_cost")
            self.curve = gui.add_uplot(
                (GRID, session.mu),
                (viser.uplot.Series(label="w"), viser.uplot.Series(label="mu(w)", stroke="blue")),
                title="oracle: mu(w)",
                scales={"x": viser.uplot.Scale(time=False)},
                aspect=1.6,
            )
            self.curve_md = gui.add_markdown("")
            self._message("preferences")
        with gui.add_folder("Context"):
            self.pref_seed = gui.add_number("hidden seed", session.pref_seed, min=0, step=1)
            self._edit(self.pref_seed, "pref_seed")
            self.context_preset = gui.add_dropdown(
                "context preset", (PICK_PRESET, *CONTEXT_PRESETS), initial_value=PICK_PRESET
            )
            self._edit(self.context_preset, "context_preset")
            self._button("Draw random context", "draw_context")
            self.leading = gui.add_text(f"x[0:{LEADING}]", "")
            self._button(f"Set x[0:{LEADING}]", "leading", lambda: self.leading.value)
            self.context_md = gui.add_markdown("")
            self._button("Apply the bandit's weight", "apply_bandit_weight")
            self.state_path = gui.add_text("bandit state", "recordings/gui-bandit.json")
            self._button("Load state", "load_state", lambda: self.state_path.value)
            self._button("Save state", "save_state", lambda: self.state_path.value)
            self._message("context")

    def _watch(self, session: Session) -> None:
        gui = self.server.gui
        self.frame = gui.add_image(session.obs[0], label="frame", format="png")
        captions = " | ".join(("composed", *self.names))
        self.maps = gui.add_image(maps_image(session), label=f"max_a Q: {captions}", format="png")
        self.status_md = gui.add_markdown("")
        self._button("Play", "play", lambda: True)
        self._button("Pause", "play", lambda: False)
        step = gui.add_button("Step")
        step.on_click(lambda _: self.mailbox.bump("step"))
        self._button("New layout", "new_layout")
        self._button("Restart", "restart")
        self.speed = gui.add_slider("speed (steps/s)", 1, MAX_SPEED, 1, int(session.speed))
        self._edit(self.speed, "speed")
        board = gui.add_slider(
            "3-D board (updates/s)",
            0,
            MAX_BOARD_RATE,
            1,
            int(session.board_rate),
            hint="while playing; 0: only when paused. Software WebGL pays for each update.",
        )
        self._edit(board, "board_rate")
        self.at_end = gui.add_dropdown("at episode end", AT_END, initial_value=session.at_end)
        self._edit(self.at_end, "at_end")
        self.layout = gui.add_text("layout", "", hint="7 cells row*10+col: agent, then objects")
        self._button("Set layout", "layout", lambda: self.layout.value)
        self._message("watch")

    def _bandit_mode(self) -> None:
        gui = self.server.gui
        self.algorithm = gui.add_dropdown("algorithm", bandits.NAMES, initial_value="hoo")
        self.params = gui.add_text("parameters", default_params("hoo"))
        self.algorithm.on_update(
            lambda _: setattr(self.params, "value", default_params(self.algorithm.value))
        )
        self.run_seed = gui.add_number("seed", 0, min=0, step=1)
        self.iterations = gui.add_number("iterations", 1000, min=1, step=1)
        start = {
            "bandit": lambda: self.algorithm.value,
            "params": lambda: self.params.value,
            "seed": lambda: self.run_seed.value,
            "iterations": lambda: self.iterations.value,
        }
        self._button("Start", "start_run", lambda: {k: get() for k, get in start.items()})
        self._button("Pause run", "pause_run", lambda: True)
        self._button("Resume run", "pause_run", lambda: False)
        self._button("Stop run", "stop_run")
        self.run_md = gui.add_markdown("No run yet: pick a bandit and press Start.")
        self.learning = gui.add_uplot(  # one point to start: uPlot never ranges empty data
            (np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1)),
            (
                viser.uplot.Series(label="t"),
                viser.uplot.Series(label="w_t", stroke="purple"),
                viser.uplot.Series(label="R_t", stroke="lightgray"),
                viser.uplot.Series(label="mean R", stroke="green", width=2),
            ),
            title="Algorithm 1: w_t, R_t, running mean",
            scales={"x": viser.uplot.Scale(time=False)},
            aspect=1.4,
        )
        self.tree = gui.add_image(
            np.full((20, 300, 3), 250, dtype=np.uint8), label="", format="png"
        )
        self._message("bandit")

    # -- showing -----------------------------------------------------------------------------

    def show(self, session: Session) -> None:
        """Push the parts of the page that `session.changed` names, then clear it."""
        changed, session.changed = session.changed, set()
        with self.server.atomic():
            if "frame" in changed:
                self.frame.image = session.obs[0]
            if changed & {"frame", "maps", "layout"}:
                self.maps.image = maps_image(session)
                self._board_due = True
                self._board_floor |= bool(changed & {"maps", "layout"})
            if changed & {"frame", "status", "weights"}:
                self.status_md.content = self._status(session)
            if "skills" in changed:
                self._show_skills(session)
            if "curve" in changed:
                self.curve.data = (GRID, session.mu)
            if changed & {"weights", "curve"}:
                self._show_weights(session)
            if changed & {"context", "curve"}:
                self._show_context(session)
            self._show_controls(session, changed)
            if "messages" in changed:
                for section, markdown in self._messages.items():
                    said = session.messages.get(section, "")
                    markdown.content = f"**{said}**" if said.startswith("Refused") else said
            run = session.run
            if run and (self._run_shown != (run.view, run.state) or "bandit" in changed):
                state_changed = self._run_shown is None or self._run_shown[1] != run.state
                due = time.monotonic() - self._plotted >= PLOT_EVERY_S
                if state_changed or due or "bandit" in changed:
                    self._show_run(session)
        self._show_board(session)

    def _show_board(self, session: Session) -> None:
        """The 3-D board, at `session.board_rate` while playing, and sent on its own: a browser
        applies a batch that touches the scene with its next 3-D render only (slow where WebGL
        runs in software, and 2-D updates behind it wait), while 2-D batches apply at once."""
        rate = session.board_rate if session.playing else float("inf")
        if not self._board_due or rate == 0 or time.monotonic() - self._board_at < 1 / rate:
            return
        self.server.flush()
        with self.server.atomic():
            self.board.show(session, self._board_floor)
        self.server.flush()
        self._board_at, self._board_floor, self._board_due = time.monotonic(), False, False

    def _status(self, session: Session) -> str:
        took = ACTION_NAMES[session.action] if session.action is not None else "-"
        if session.over:
            what = OBJECTS[session.collected] if session.collected >= 0 else "nothing"
            now = f"episode over: collected **{what}** (w = {session.weights[0]:.2f})"
        else:
            now = f"next: **{ACTION_NAMES[session.next_action]}** (w = {session.weights[0]:.2f})"
        state = "playing" if session.playing else "paused"
        lines = [
            f"step **{session.steps}** · took **{took}** · return **{session.ret:.2f}** · {state}",
            now,
            f"last {session.last_episode}" if session.last_episode else "no episode finished yet",
        ]
        return "\n\n".join(lines)

    def _show_skills(self, session: Session) -> None:
        names = ", ".join(f"**{name}**" for name in session.source.names)
        loading = f" · loading **{session.loading}** ..." if session.loading else ""
        self.skills_md.content = (
            f"{names} from **{session.skills_spec}**, tau {session.source.tau:g}; "
            f"the oracle's truth over {len(session.truth.layouts)} layouts{loading}"
        )

    def _show_weights(self, session: Session) -> None:
        w = session.weights
        each = ", ".join(f"{name} {wi:.2f}" for name, wi in zip(self.names, w, strict=True))
        self.weights_md.content = f"**w = {w[0]:.2f}** on the simplex: {each}; tau {session.tau:g}"
        mu_w = session.mu[round(float(w[0]) * (len(GRID) - 1))]  # on the curve's 0.01 grid
        best_w, best_mu = session.best
        self.curve_md.content = (
            f"oracle: **w\\* = {best_w:.2f}**, mu(w\\*) = {best_mu:.4f} · your w = {w[0]:.2f}: "
            f"mu = {mu_w:.4f} (greedy, at the skills' tau {session.source.tau:g})"
        )

    def _show_context(self, session: Session) -> None:
        best_w, best_mu = session.oracle_for_context
        oracle = f"**oracle** w\\*(x) = {best_w:.2f} (mu {best_mu:.4f})"
        if session.bandit_weight is None and session.context_bandit:
            bandit = "**bandit**: asking ..."
        elif session.bandit_weight is None:
            bandit = "**bandit**: none yet (start linucb or lints in Bandit mode, or load a state)"
        else:
            live = session.context_bandit == "run"
            source = session.run.bandit if live else session.loaded
            where = f"{source.name}, {'live run' if live else 'loaded'}, t = {source.t}"
            bandit = f"**bandit** ({where}) w = {session.bandit_weight[0]:.2f}"
        mean = float(session.context.mean())
        self.context_md.content = (
            f"x: 100 numbers in [0, 5], mean {mean:.2f}\n\n{bandit} · {oracle}"
        )

    def _show_controls(self, session: Session, changed: set[str]) -> None:
        """The controls whose values the session set itself (see `Session`)."""
        if "sliders" in changed:
            for slider, raw in zip(self.sliders, session.raw_weights, strict=True):
                slider.value = float(raw)
            self.tau.value = session.tau
        if changed & {"prefs", "preset"}:
            self.preset.value = session.preset
        if "prefs" in changed:
            for number, value in zip(self.values, session.values, strict=True):
                number.value = float(value)
            self.step_cost.value = session.step_cost
        if "context_controls" in changed:
            self.pref_seed.value = session.pref_seed
            self.context_preset.value = PICK_PRESET
            self.leading.value = ", ".join(f"{v:.2f}" for v in session.context[:LEADING])
        if "layout" in changed:
            self.layout.value = " ".join(str(cell) for cell in session.layout)
        if "skills" in changed:
            self.skills_spec.value = session.skills_spec

    def _show_run(self, session: Session) -> None:
        run, view = session.run, session.run.view
        self._run_shown, self._plotted = (view, run.state), time.monotonic()
        t = np.arange(1, view.t + 1, dtype=np.float64)
        mean = np.cumsum(view.rewards) / t
        if view.t:
            self.learning.data = (t, view.weights, view.rewards, mean)
        spec = run.spec
        params = ", ".join(f"{k}={v:g}" for k, v in spec.params.items()) or "defaults"
        lines = [
            f"**{spec.bandit}** ({params}), {spec.preset}, seed {spec.seed}: "
            f"**t = {view.t}** / {run.iterations}, {run.state}"
        ]
        if view.t:
            lines.append(
                f"mean R {mean[-1]:.4f} · last w {view.weights[-1]:.2f} · regret {view.regret:.2f}"
                + (f" · estimate w = {view.estimate:.2f}" if view.estimate is not None else "")
            )
        lines.append(f"recording: {run.record}" if run.record else "not recorded (no --record)")
        self.run_md.content = "\n\n".join(lines)
        info = view.info
        if spec.bandit == "hoo":
            self.tree.label = "HOO tree: cells of w by depth, shaded by mean (grey: unplayed)"
            self.tree.image = tree_image(info)
        elif "counts" in info:
            where = np.asarray(info.get("arms", info.get("points")))[:, 0]
            self.tree.label = "selections per arm, at its w"
            self.tree.image = arms_image(where, np.asarray(info["counts"]))

    def stop(self) -> None:
        self.server.stop()


class Board:
    """The board in the 3-D scene: walls, the six objects, the agent; the floor shows the
    composed values max_a Q_w of each cell (blue low, yellow high)."""

    def __init__(self, server: viser.ViserServer) -> None:
        scene = server.scene
        scene.set_up_direction("+z")
        scene.configure_default_lights(cast_shadow=False)  # shadows cost most in software WebGL
        scene.configure_environment_map(None)
        flat = {"cast_shadow": False, "receive_shadow": False}
        server.initial_camera.position = (0.0, -13.0, 16.0)  # far: software WebGL pays per pixel
        server.initial_camera.look_at = (0.0, 0.0, 0.0)
        for cell in np.flatnonzero(WALL.ravel()):
            x, y = self.xy(int(cell))
            scene.add_box(
                f"/board/walls/{cell}", WALL_COLOUR, (1.0, 1.0, 0.8), position=(x, y, 0.4), **flat
            )
        blank = np.zeros((SIZE * MAP_SCALE, SIZE * MAP_SCALE, 3), dtype=np.uint8)
        self.floor = scene.add_image("/board/floor", blank, SIZE, SIZE, format="png", **flat)
        self.objects = []
        for name in OBJECTS:
            colour, shape = name.split("_")
            if shape == "circle":
                node = scene.add_icosphere(f"/board/{name}", 0.32, COLOURS[colour], **flat)
            else:
                node = scene.add_box(f"/board/{name}", COLOURS[colour], (0.6, 0.6, 0.6), **flat)
            self.objects.append(node)
        self.agent = scene.add_icosphere("/board/agent", 0.22, AGENT_COLOUR, **flat)

    @staticmethod
    def xy(cell: int) -> tuple[float, float]:
        row, col = divmod(cell, SIZE)
        return col - (SIZE - 1) / 2, (SIZE - 1) / 2 - row

    def show(self, session: Session, floor: bool) -> None:
        if floor:
            values = session.composed.max(axis=-1)
            image = value_map_image(values, float(values.min()), float(values.max()))
            # the scene draws an image's first row at -y: flip it, so row 0 lies at +y as above
            self.floor.image = image[::-1].repeat(4, axis=0).repeat(4, axis=1)
        for i, (node, cell) in enumerate(zip(self.objects, session.layout[1:], strict=True)):
            node.position = (*self.xy(int(cell)), 0.32)
            node.visible = not (session.over and session.collected == i)
        self.agent.position = (*self.xy(session.agent), 0.9)
