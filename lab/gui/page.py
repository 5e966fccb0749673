"""`Page`: the page of `lab gui` (viser 1.1), its controls built once, and `show`, which pushes
what the session changed to every open tab. It composes the session's skills, two to six (`lab
gui --tasks`), and says which, in the order of their weights, and their tau.

A control's callback only puts the newest value into the page's `lab.gui.mailbox.Mailbox`, and
only for a person's edit: a value the loop shows (`show`) fires no request back. Every tab sees
the one server-side state, so several tabs stay consistent and a browser that reconnects gets
the page as it is now. Control handles are named for what they are (`tau_input`,
`preset_dropdown`, `frame_image`, ...), apart from the session values they show.

Left: Help; Skills; Manual weights (two skills: one slider, the first skill's weight w, the
second getting 1 - w, and w typed; more: a slider per skill, normalised onto the simplex; tau
typed); Preferences (two skills: the oracle's mu(w) plotted, w*, its interval and the manual w
marked; more: mu at the weights, w* and the grid's best weights in a table; the words are
`lab.gui.texts`'); Context (a state uploaded); Downloads. Right: Watch (its buttons and speed
first; the frame, scaled up by the browser pixel for pixel; the composed and per-skill value
maps max_a Q(s, a) of the layout, the agent's cell outlined, and their colour bar; the action,
step count, return) and Bandit mode (`lab.gui.bandit_view`). Centre: the board in 3-D, the
composed values on its floor; while playing it follows the agent's steps a few times a second
(each update of the scene costs the browser a 3-D render, dear where WebGL runs in software)
and a new layout at once; everything at once when paused.

Every typed number is a text field whose text goes to the session as typed
(`lab.gui.fields`): the session shows back the value in use, or a refusal beside the field.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from collections.abc import Callable
from typing import Any

import viser
import viser.uplot

from lab.env.game import OBJECTS
from lab.gui import pictures
from lab.gui.bandit_view import BanditView
from lab.gui.context_panel import CONTEXT_PRESETS, LEADING
from lab.gui.downloads import KINDS, MAKERS
from lab.gui.fields import number_text
from lab.gui.guard import Guard, guarded_viser_server
from lab.gui.mailbox import Mailbox
from lab.gui.pictures import Board, maps_caption, maps_picture
from lab.gui.preferences_panel import PREFERENCE_PRESETS
from lab.gui.session import Session
from lab.gui.state import ALL_PARTS
from lab.gui.texts import (
    HELP,
    context_text,
    oracle_text,
    skills_text,
    status_text,
    weights_text,
)
from lab.gui.watch_panel import AT_END, MAX_BOARD_RATE, MAX_SPEED

PLOT_EVERY_S = 0.2  # the bandit's plots refresh at most this often
EDITS_SETTLE_S = 0.15
"""How long a button that reads fields waits: viser's client sends a field's edits at most
every 50 ms, but a click at once (a Start pressed just after typing a seed read the old one)."""
LAYOUTS_A_SECOND = 2
"""The most new layouts the 3-D board shows a second while playing (at the top speed episodes
come faster; each render of the scene is dear in software WebGL)."""
PICK_PRESET = "(pick a preset)"
# The panels' images (viser gives them an inline max-width) fill their panel's width, scaled
# nearest-neighbour: the frame and the maps are sent at their own size, and show crisp and large.
# A slider's own number box is hidden: it turns what is typed into another number (7 into the
# slider's maximum, 1e3 into 13) and sends both; the page's typed numbers are its text fields.
CSS = (
    '<style>img[style*="max-width"] { width: 100%; image-rendering: pixelated; }'
    " td, th { padding: 0.05em 0.4em; white-space: nowrap; }"  # tables: a row a line
    " .mantine-Slider-root + .mantine-NumberInput-root { display: none; } </style>"
)
WIDE_FROM = 5
"""Skills from which the panels are made wider (their weight vectors fill a table's row)."""

if importlib.util.find_spec("cv2") is None:
    # viser tries `import cv2` before each image it encodes (falling back to imageio); an import
    # that fails is searched for again every time, half a millisecond a frame. None in
    # sys.modules makes it fail at once, as it would anyway.
    sys.modules["cv2"] = None


class Page:
    """The viser server and its page; `show` pushes what the session changed.

    Only the browser that opened `url` (it holds the page's secret token) may use the page:
    `lab.gui.guard` refuses every other connection.
    """

    def __init__(self, session: Session, host: str, port: int) -> None:
        self.mailbox = Mailbox()
        self._downloads = Mailbox()
        """the downloads asked for: kind -> the id of the browser that asked"""
        self.guard = Guard(host)
        self.server = guarded_viser_server(
            self.guard, host=host, port=port, label="composition lab", verbose=False
        )
        self.url = self.guard.url(host, self.server.get_port())
        """the page's address with its token, as `lab gui` prints it"""
        self.names = session.source.names
        gui = self.server.gui
        gui.configure_theme(show_share_button=False)
        gui.add_html(CSS)
        gui.main_panel.dock_left()
        if len(self.names) >= WIDE_FROM:
            gui.main_panel.set_width(440)
        self._message_mds: dict[str, Any] = {}
        with gui.add_folder("Help", expand_by_default=False):
            gui.add_markdown(HELP)
        self._skills_controls(session)
        self._weights_controls(session)
        self._preferences_controls(session)
        self._context_controls(session)
        self._downloads_controls()
        panel = gui.add_panel()
        with panel.add_tab("Watch"):
            self._watch_controls(session)
        with panel.add_tab("Bandit mode"):
            self.bandit = BanditView(self.server, self.names, self._button)
            self._message("bandit")
        self.start_button, self.learning_plot = self.bandit.start_button, self.bandit.learning_plot
        panel.dock_right()
        panel.set_width(420 if len(self.names) >= WIDE_FROM else 340)
        self.board = Board(self.server)
        self._board_at, self._board_changes = 0.0, set()
        session.changed |= ALL_PARTS  # a new page shows all of it
        self.show(session)

    # -- building ----------------------------------------------------------------------------

    def _edit(self, handle: Any, key: str) -> None:
        """On a person's edit of `handle`, put its newest value under `key`."""

        def edited(event: viser.GuiEvent) -> None:
            if event.client is not None:  # not a value the loop set
                self.mailbox.put(key, handle.value)

        handle.on_update(edited)

    def _button(self, label: str, key: str, value: Callable[[], Any] | None = None) -> Any:
        """A button that puts `value()` under `key` (True without `value`). A `value` reads
        the page's fields: it waits `EDITS_SETTLE_S` first, for their last edits to arrive."""
        button = self.server.gui.add_button(label)

        def clicked(_: viser.GuiEvent) -> None:
            if value is None:
                self.mailbox.put(key)
                return
            time.sleep(EDITS_SETTLE_S)
            self.mailbox.put(key, value())

        button.on_click(clicked)
        return button

    def _message(self, section: str) -> None:
        self._message_mds[section] = self.server.gui.add_markdown("")

    def _skills_controls(self, session: Session) -> None:
        gui = self.server.gui
        with gui.add_folder("Skills"):
            self.skills_md = gui.add_markdown("")
            self.skills_input = gui.add_text(
                "skills",
                session.skills_spec,
                hint=f"shipped, oracle or DIR, with skills of {', '.join(self.names)}",
            )
            self._button("Load skills", "skills", lambda: self.skills_input.value)
            self._message("skills")

    def _weights_controls(self, session: Session) -> None:
        """Two skills: one slider, the first skill's weight w; more: a slider a skill."""
        gui = self.server.gui
        with gui.add_folder("Manual weights"):
            self.weight_sliders = []
            if len(self.names) == 2:
                first, second = self.names
                slider = gui.add_slider(
                    f"w ({first}); {second} gets 1 - w",
                    0.0,
                    1.0,
                    0.01,
                    float(session.weights[0]),
                    hint=f"the weight of {first} in [0, 1]; {second}'s is 1 - w",
                )
                self._edit(slider, "w")
                self.weight_sliders.append(slider)
                self.w_input = gui.add_text(
                    "w typed",
                    number_text(session.weights[0]),
                    hint=f"type {first}'s weight w, a number in [0, 1]",
                )
                self._edit(self.w_input, "w_typed")
            for i, name in enumerate(self.names if len(self.names) > 2 else ()):
                slider = gui.add_slider(
                    name,
                    0.0,
                    1.0,
                    0.01,
                    float(session.raw_weights[i]),
                    hint="in [0, 1]; the weights are these over their sum",
                )
                self._edit(slider, f"weight/{i}")
                self.weight_sliders.append(slider)
            self.tau_input = gui.add_text(
                "tau", number_text(session.tau), hint="the composition's temperature, > 0"
            )
            self._edit(self.tau_input, "tau")
            self.weights_md = gui.add_markdown("")
            self._message("weights")

    def _preferences_controls(self, session: Session) -> None:
        gui = self.server.gui
        with gui.add_folder("Preferences"):
            self.preset_dropdown = gui.add_dropdown(
                "preset", PREFERENCE_PRESETS, initial_value=session.preset
            )
            self._edit(self.preset_dropdown, "preset")
            self.value_inputs = []
            for k, name in enumerate(OBJECTS):
                number = gui.add_text(f"v({name})", number_text(session.values[k]))
                self._edit(number, f"value/{k}")
                self.value_inputs.append(number)
            self.step_cost_input = gui.add_text(
                "step cost", number_text(session.step_cost), hint="paid each step, >= 0"
            )
            self._edit(self.step_cost_input, "step_cost")
            self.curve_plot = None  # mu(w) is a curve for two skills only
            if len(self.names) == 2:  # the truth's grid is then (w, 1 - w) for w on GRID
                self.curve_plot = gui.add_uplot(
                    pictures.curve_data(session),
                    pictures.CURVE_SERIES,
                    title=f"oracle: mu(w), w the weight of {self.names[0]}",
                    scales=pictures.curve_axes(session),
                    aspect=1.6,
                    padding=(18, 12, 0, 0),  # room for the top tick's label
                )
            self.curve_md = gui.add_markdown("")
            self._message("preferences")

    def _context_controls(self, session: Session) -> None:
        gui = self.server.gui
        with gui.add_folder("Context"):
            self.pref_seed_input = gui.add_text(
                "hidden seed", str(session.pref_seed), hint="a whole number >= 0"
            )
            self._edit(self.pref_seed_input, "pref_seed")
            self.context_preset_dropdown = gui.add_dropdown(
                "context preset", (PICK_PRESET, *CONTEXT_PRESETS), initial_value=PICK_PRESET
            )
            self._edit(self.context_preset_dropdown, "context_preset")
            self._button("Draw random context", "draw_context")
            self.leading_input = gui.add_text(f"x[0:{LEADING}]", "")
            self._button(f"Set x[0:{LEADING}]", "leading", lambda: self.leading_input.value)
            self.context_md = gui.add_markdown("")
            self._button("Apply the bandit's weight", "apply_bandit_weight")
            upload = gui.add_upload_button(
                "Upload a bandit state",
                mime_type="application/json",
                hint="a contextual bandit's state (Downloads: the bandit's state) or a sweep's "
                "checkpoint",
            )
            upload.on_upload(
                lambda _: self.mailbox.put("load_state", (upload.value.name, upload.value.content))
            )
            self._message("context")

    def _downloads_controls(self) -> None:
        """A button per download (`lab.gui.downloads`), sent to the browser that pressed it."""
        gui = self.server.gui
        with gui.add_folder("Downloads"):
            for kind, words in KINDS.items():
                button = gui.add_button(words, icon=viser.Icon.DOWNLOAD)
                button.on_click(lambda event, kind=kind: self._downloads.put(kind, event.client_id))
            self._message("downloads")

    def _watch_controls(self, session: Session) -> None:
        """The controls first (in view on a 1280x720 screen), then the frame and the maps."""
        gui = self.server.gui
        actions = gui.add_button_group("", ("Play", "Pause", "Step", "Restart", "New layout"))
        actions.on_click(lambda event: self._watch_action(event.target.value))
        self.speed_slider = gui.add_slider("speed (steps/s)", 1, MAX_SPEED, 1, int(session.speed))
        self._edit(self.speed_slider, "speed")
        self.status_md = gui.add_markdown("")
        self.frame_image = gui.add_image(session.obs[0], label="frame", format="png")
        self.maps_image = gui.add_image(
            maps_picture(session), label=maps_caption(self.names), format="png"
        )
        self.scale_image = gui.add_image(
            pictures.colour_bar(), label=pictures.colour_bar_caption(session), format="png"
        )
        self.board_rate_slider = gui.add_slider(
            "3-D board (updates/s)",
            0,
            MAX_BOARD_RATE,
            1,
            int(session.board_rate),
            hint="while playing; 0: only when paused. Software WebGL pays for each update.",
        )
        self._edit(self.board_rate_slider, "board_rate")
        self.at_end_dropdown = gui.add_dropdown(
            "at episode end", AT_END, initial_value=session.at_end
        )
        self._edit(self.at_end_dropdown, "at_end")
        self.layout_input = gui.add_text(
            "layout", "", hint="7 cells row*10+col: agent, then objects"
        )
        self._button("Set layout", "layout", lambda: self.layout_input.value)
        self._message("watch")

    def _watch_action(self, action: str) -> None:
        """A press of one of Watch's buttons (Step counts every press)."""
        if action == "Step":
            self.mailbox.bump("step")
        elif action in ("Play", "Pause"):
            self.mailbox.put("play", action == "Play")
        else:
            self.mailbox.put({"Restart": "restart", "New layout": "new_layout"}[action])

    # -- showing -----------------------------------------------------------------------------

    def show(self, session: Session) -> None:
        """Push the parts of the page that `session.changed` names, then clear it."""
        changed, session.changed = session.changed, set()
        with self.server.atomic():
            if "frame" in changed:
                self.frame_image.image = session.obs[0]
            if changed & {"frame", "maps", "layout"}:
                self.maps_image.image = maps_picture(session)
            if changed & {"maps", "layout"}:  # the scale's ends move with the maps only
                self.scale_image.label = pictures.colour_bar_caption(session)
            self._board_changes |= changed & {"frame", "maps", "layout"}
            if changed & {"frame", "status", "weights"}:
                self.status_md.content = status_text(session)
            if "skills" in changed:
                self.skills_md.content = skills_text(session)
            if changed & {"curve", "weights"} and self.curve_plot is not None:
                self.curve_plot.data = pictures.curve_data(session)
                if "curve" in changed:
                    self.curve_plot.scales = pictures.curve_axes(session)
            if changed & {"weights", "curve"}:
                self.weights_md.content = weights_text(session)
                self.curve_md.content = oracle_text(session)
            if changed & {"context", "curve"}:
                self.context_md.content = context_text(session)
            self._show_controls(session, changed)
            self._send_downloads(session)
            if "messages" in changed:
                for section, markdown in self._message_mds.items():
                    said = session.section_message(section).split("\n\n")
                    markdown.content = "\n\n".join(
                        f"**{line}**" if line.startswith(("Refused", "Failed")) else line
                        for line in said
                    )
            run, shown = session.run, self.bandit.shown
            if run and (shown != (run.view, run.state) or "bandit" in changed):
                state_changed = shown is None or shown[1] != run.state
                due = time.monotonic() - self.bandit.plotted >= PLOT_EVERY_S
                if state_changed or due or "bandit" in changed:
                    self.bandit.show(session)
        self._show_board(session)

    def _send_downloads(self, session: Session) -> None:
        """Each download asked for since last time, made from the session now and sent to the
        browser that asked (if it is still here); why not, in the page."""
        asked = self._downloads.take()
        clients = self.server.get_clients() if asked else {}
        for kind, client_id in asked.items():
            try:
                name, content = MAKERS[kind](session)
            except ValueError as error:
                session.say("downloads", f"Refused: {error}")
                continue
            if client_id in clients:  # (a browser that has gone gets nothing)
                clients[client_id].send_file_download(name, content, save_immediately=True)
                session.say("downloads", f"sent {name} ({len(content):,} bytes) to your browser")

    def _show_board(self, session: Session) -> None:
        """The 3-D board: a new layout (a new episode) at once but at most `LAYOUTS_A_SECOND`
        times a second, the agent's steps at `session.board_rate` while playing (0: neither
        while playing), everything at once when paused. Sent on its own: a browser applies a
        batch that touches the scene with its next 3-D render only (slow where WebGL runs in
        software, and 2-D updates behind it wait), while 2-D batches apply at once."""
        changes = self._board_changes
        rate = session.board_rate if session.playing else float("inf")
        if not changes or rate == 0:
            return
        if "layout" in changes:
            rate = max(rate, LAYOUTS_A_SECOND)
        if time.monotonic() - self._board_at < 1 / rate:
            return
        self.server.flush()
        with self.server.atomic():
            self.board.show(session, floor=bool(changes & {"maps", "layout"}))
        self.server.flush()
        self._board_at, self._board_changes = time.monotonic(), set()

    def _show_controls(self, session: Session, changed: set[str]) -> None:
        """The controls whose values the session set itself (see `SessionState`)."""
        if "sliders" in changed:
            if len(self.names) == 2:  # the one slider: w, the first skill's weight
                self.weight_sliders[0].value = float(session.weights[0])
            else:
                for slider, raw in zip(self.weight_sliders, session.raw_weights, strict=True):
                    slider.value = float(raw)
        if "w_field" in changed and len(self.names) == 2:
            self.w_input.value = number_text(round(float(session.weights[0]), 6))
        if "tau_field" in changed:
            self.tau_input.value = number_text(session.tau)
        if changed & {"prefs", "preset"}:
            self.preset_dropdown.value = session.preset
        if "prefs" in changed:
            for number, value in zip(self.value_inputs, session.values, strict=True):
                number.value = number_text(value)
            self.step_cost_input.value = number_text(session.step_cost)
        if "context_controls" in changed:
            self.pref_seed_input.value = str(session.pref_seed)
            self.context_preset_dropdown.value = PICK_PRESET
            self.leading_input.value = ", ".join(f"{v:.2f}" for v in session.context[:LEADING])
        if "layout" in changed:
            self.layout_input.value = " ".join(str(cell) for cell in session.layout)
        if "skills" in changed:
            self.skills_input.value = session.skills_spec
        if "at_end" in changed:
            self.at_end_dropdown.value = session.at_end

    def stop(self) -> None:
        """Stop the server (every tab loses its connection)."""
        self.server.stop()
