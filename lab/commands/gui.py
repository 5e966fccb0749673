"""`lab gui`: the live web GUI (viser), where a person composes the skills by hand and watches.

    lab gui [--host 127.0.0.1] [--port 8080] [--skills shipped|oracle|DIR]
            [--tasks purple_circle,beige_square] [--record FILE.rrd]
            [--connect [URL] | --spawn | --serve]

It composes the skills of `--tasks`, two to six of the six objects' (in the order of their
weights; the shipped skills are purple_circle and beige_square: other tasks take `--skills
oracle` or a directory). The page (`lab.gui`) shows: the skills composed, in that order, and
their tau; the manual weights and tau (two skills: one slider, the first skill's weight w, the
second getting 1 - w; more: a slider per skill, normalised onto the simplex; a value outside
[0, 1] is refused with a message); the preference (object values and step cost) with the exact
oracle's numbers (two skills: the curve mu(w) and the best w* with its interval; more: mu at the
weights, the best weight vector w* with mu(w*), how many grid weights tie with it, and the grid's
five best); a context x (drawn, a preset or its leading coordinates edited) with a contextual
bandit's weight for it beside the oracle's w*(x); the composed agent playing live, greedy on
Eq. 9, with the frame, the value maps, a 3-D board; and bandit mode: Algorithm 1
(`lab.loop.runs.Runs`, its bandit made for the number of skills) started from the page, each
skill's w_t, R_t and the running mean growing live with HOO's tree or the arms' counts, recorded
with `--record` (`lab.record.writer.RunRecording`); a bandit that refuses these skills says why
in the page. Ctrl-C stops the server, the run and its recording cleanly.

Only the browser that opened the printed URL may use the page: it carries a secret token, and
the server refuses connections from other origins or hosts (`lab.gui.guard`). The page reads
and writes no file on the server: bandit states and plots are uploaded and downloaded through
the browser (`lab.gui.downloads`). `--record FILE` is claimed at start-up (refused if it
exists, unless `--force`, or if it cannot be written, or if another process writes it) and
held while the GUI runs; later runs never overwrite a file. With
--connect, --spawn or --serve each recorded run streams live to a Rerun viewer as well
(`lab.record.live`).
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from pathlib import Path

from lab.commands.agent import SkillSettings
from lab.commands.outputs import check_new, writing
from lab.commands.settings import (
    MAX_SEED,
    MAX_THREADS,
    THREADS,
    check_port,
)
from lab.record.live import Live, LiveSettings


@dataclass(frozen=True)
class GuiSettings(LiveSettings, SkillSettings):
    """Settings of `lab gui`."""

    host: str = "127.0.0.1"
    """address to serve on (the page, and the Rerun viewer of --serve): loopback by default; any
    other address warns (plain HTTP: the page's token can be read on the way)"""
    port: int = 8080
    """port to serve on (if it is taken, viser takes the next free one; the printed URL is right)"""
    record: str = ""
    """write each bandit run started in the page to this new .rrd (later ones to the next free
    FILE-2.rrd, FILE-3.rrd, ...)"""
    force: bool = False
    """let the first run overwrite an existing --record file"""
    seed: int = field(default=0, metadata={"range": (0, MAX_SEED)})
    """seed of the layouts and contexts the page draws"""
    threads: int = field(default=THREADS, metadata={"range": (1, MAX_THREADS)})
    """torch threads"""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.host:
            raise ValueError("--host must be an address to serve on, e.g. 127.0.0.1")
        check_port("--port", self.port)
        if self.record and Path(self.record).suffix != ".rrd":
            raise ValueError(f"--record must name an .rrd file, got {self.record!r}")
        self.check_live()
        if self.streaming() and not self.record:
            raise ValueError(
                f"{self.streaming()[0]} streams the runs that --record writes: give --record"
                " FILE.rrd too"
            )


def claim_record(held: contextlib.ExitStack, record: Path, force: bool) -> None:
    """Hold `record`'s lock in `held`; ValueError (one line) if another process writes it, it
    exists (unless `force`), or it cannot be written."""
    try:
        held.enter_context(writing(record))
        check_new(record, force, "--record")
        existed = record.exists()
        with open(record, "ab"):  # creates it, or opens it without changing it
            pass
        if not existed:
            record.unlink()
    except OSError as error:
        why = error.strerror or str(error)
        raise ValueError(f"--record {record} cannot be written: {why}") from None


def main(settings: GuiSettings) -> None:
    """Serve the live web GUI: compose the skills by hand, watch the agent, run bandits."""
    with contextlib.ExitStack() as held:
        if settings.record:  # refused at once, before seconds of loading
            claim_record(held, Path(settings.record), settings.force)
        viewer = held.enter_context(Live(settings))
        viewer.start()
        # Imported here, not above: `lab gui --help` needs neither torch nor viser (seconds).
        import skills
        from lab.gui.guard import is_loopback
        from lab.gui.server import LiveGui
        from lab.gui.session import Session
        from lab.loop.truth import cache_directory

        held.enter_context(skills.use_threads(settings.threads))
        print(
            f"loading skills {settings.skills!r} ({', '.join(settings.task_names())}) ...",
            flush=True,
        )
        session, live = None, None
        try:  # Ctrl-C at any moment is the way to stop the GUI: "stopped", exit 0
            session = Session(
                settings.skills,
                settings.truth_layouts,
                settings.max_steps,
                settings.seed,
                settings.record,
                settings.force,
                settings.tau,
                cache_directory(),
                settings.compose,
                settings.task_names(),
                viewer.url,
            )
            live = LiveGui(session, settings.host, settings.port)
            if not is_loopback(settings.host):
                print(
                    f"warning: serving on {settings.host}, not loopback: the page is plain HTTP, "
                    "so anyone who can watch the traffic can read its token and use it",
                    flush=True,
                )
            print(
                f"the oracle's truth over {settings.truth_layouts} layouts is computed in the "
                f"background (the first time for these skills under a minute for two, longer "
                f"for more; then seconds: it is kept in {cache_directory()}); the page shows "
                "its progress",
                flush=True,
            )
            print(f"lab gui: {live.url}  (Ctrl-C stops it)", flush=True)
            while live.alive:
                time.sleep(0.2)
        except KeyboardInterrupt:
            print("\nstopping ...", flush=True)
        finally:
            if live is not None:
                live.close()
            elif session is not None:
                session.close()
        if session is not None and session.runs_started and session.record:
            print(f"recording: {session.record} (later runs beside it: -2, -3, ...)", flush=True)
        if live is not None and live.failure is not None:
            raise RuntimeError(f"lab gui failed: {live.failure!r}") from live.failure
        print("lab gui stopped.", flush=True)
