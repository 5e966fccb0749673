"""`lab gui`: the live web GUI (viser), where a person composes the skills by hand and watches.

    lab gui [--host 127.0.0.1] [--port 8080] [--skills shipped|oracle|DIR] [--record FILE.rrd]

The page (`lab.gui`) shows: the skills composed; a weight slider per skill (normalised to the
simplex, two skills read as one w, the first skill's) and tau; the preference (object values and
step cost) with the exact oracle's mu(w) and best weight w*; a context x (drawn, a preset or its
leading coordinates edited) with a contextual bandit's weight for it beside the oracle's w*(x);
the composed agent playing live, greedy on Eq. 9, with the frame, the value maps, a 3-D board;
and bandit mode: Algorithm 1 (`lab.loop.runs.Runs`) started from the page, its w_t, R_t, running
mean and HOO tree growing live, recorded with `--record` (`lab.record.writer.RunRecording`).
Ctrl-C stops the server, the run and its recording cleanly.
"""

from __future__ import annotations

import ipaddress
import time
from dataclasses import dataclass
from pathlib import Path

from lab.commands.settings import THREADS, check_port
from lab.env.collect import check_max_steps


@dataclass(frozen=True)
class GuiSettings:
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
    threads: int = THREADS
    """torch threads"""

    def __post_init__(self) -> None:
        if not self.host:
            raise ValueError("--host must be an address to serve on, e.g. 127.0.0.1")
        check_port("--port", self.port)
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


def main(settings: GuiSettings) -> None:
    """Serve the live web GUI: compose the skills by hand, watch the agent, run bandits."""
    # Imported here, not above: `lab gui --help` needs neither torch nor viser (seconds to load).
    import skills
    from lab.gui.server import LiveGui
    from lab.gui.session import Session

    with skills.use_threads(settings.threads):
        print(f"loading skills {settings.skills!r} and the oracle's truth ...", flush=True)
        try:
            session = Session(
                settings.skills,
                settings.truth_layouts,
                settings.max_steps,
                settings.seed,
                settings.record,
            )
        except KeyboardInterrupt:
            print("lab gui stopped.", flush=True)
            return
        live = LiveGui(session, settings.host, settings.port)
        if not is_loopback(settings.host):
            print(
                f"warning: serving on {settings.host}, not loopback: anyone who can reach this "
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
