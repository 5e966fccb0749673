"""The Watch panel's part of the session: the composed agent playing, greedy on Eq. 9,

    Q_w(s, a) = tau * log( sum_i w_i * exp(Q_i(s, a) / tau) ),

(or on the original code's max_i w_i Q_i, `lab gui --compose max-weighted`, which is not Eq. 9)
at the manual weights and tau, on a layout drawn, replayed or typed in; its frame, value maps
and the 3-D board's pace."""

from __future__ import annotations

import re

import numpy as np

from lab.env.game import OBJECTS, check_layout, random_layout
from lab.gui.state import SessionState

FOLLOW_RUN = "the run's latest episode"
AT_END = ("new layout", "same layout", "pause", FOLLOW_RUN)
"""What the agent does when an episode ends, while playing (`FOLLOW_RUN`: play the bandit run's
latest episode, its layout at its w_t)."""
MAX_SPEED = 60
"""The agent's fastest pace, in steps/s."""
MAX_BOARD_RATE = 30
BOARD_RATE = 1
"""The 3-D board's updates/s while the agent plays, at first (0: only when paused)."""


class WatchPanel(SessionState):
    """One episode at a time of the composed agent: play, pause, step, restart, new layout."""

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

    def new_layout(self) -> None:
        self._start(random_layout(self.rng))

    def restart(self) -> None:
        self._start(self.layout)

    def play(self, playing: bool) -> None:
        if playing and self.over:
            self.restart()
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
        elif self.at_end == "new layout":
            self.new_layout()
        elif self.at_end == FOLLOW_RUN:
            try:
                self.watch_run()
            except ValueError as error:  # no run to follow: play stops, and says why
                self.say("watch", f"Refused: {error}")
        else:
            self.restart()

    def watch_run(self) -> str:
        """Play the bandit run's latest episode: its layout at the weights w_t it chose (the
        greedy agent then plays the very episode the run played); at each episode's end, the
        run's latest again."""
        run = self.run
        if run is None or not run.view.t:
            self.playing = False
            self.changed.add("status")
            raise ValueError("no run's episode to watch: start a run in Bandit mode")
        view = run.view
        self.raw_weights = view.weights[-1].copy()
        self.at_end, self.playing = FOLLOW_RUN, True
        self.changed |= {"sliders", "w_field", "at_end"}
        self._start(view.layout)
        return f"watching the run's episode t = {view.t} ({self.weight_text()}) in Watch"

    def step(self) -> None:
        """The composed agent's greedy action (the rule at the current weights and tau)."""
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

    @property
    def agent(self) -> int:
        """The agent's cell, row * 10 + col."""
        return int(self.env.state[0, 0])

    def _start(self, layout: np.ndarray) -> None:
        """A fresh episode on `layout`: its value maps, and the agent's first choice."""
        self.layout = np.asarray(layout, dtype=np.int64)
        self.obs, _ = self.env.reset(options={"layout": self.layout})
        self.steps, self.ret, self.action, self.over, self.collected = 0, 0.0, None, False, -1
        self.maps = self.source.maps_to_show(self.layout[None])[:, 0]  # [n_skills, 58, 5]
        self.changed |= {"layout", "frame"}
        self._look()
        self._decide()

    def _look(self) -> None:
        """After the agent moved: the skills' Q at its cell, and its next action."""
        self.q_here = self.source.q(self.obs, self.env.state)[:, 0]  # [n_skills, 5]
        self._choose()

    def _decide(self) -> None:
        """After the weights or tau changed: the composed value map and the next action."""
        self.composed = self.composition(self.maps, self.weights, self.tau)  # [58, 5]
        self.changed |= {"weights", "maps"}
        self._choose()

    def _choose(self) -> None:
        """The rule at the agent's cell, greedy: the action the next step takes."""
        self.next_action = int(np.argmax(self.composition(self.q_here, self.weights, self.tau)))
        self.changed.add("status")
