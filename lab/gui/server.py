"""`LiveGui`: a session served, its page (a viser server) and the loop thread between them.

Threads: viser's callbacks only leave the newest value asked for under a key in the page's
`Mailbox` (latest wins, no queue); the loop thread takes them, applies them to the `Session`,
steps the agent on time and pushes what changed to the page. A bandit run advances in a worker
thread of its own (`lab.gui.background_run.BackgroundRun`), and skills load in another, so
neither stalls the live view. A request the session refuses, and any error a request, a step or
the background work raises, leaves a message in the page, and the loop goes on; if the loop does
end (the page failing to show, again and again), `failure` keeps why (`lab gui` then exits
non-zero with it).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from lab.gui.page import Page
from lab.gui.session import Session

SHOW_FAILURES = 3
"""Failures in a row of showing the page after which the loop ends (`lab gui` exits non-zero)."""


def guarded(session: Session, section: str, what: str, step: Callable[[], None]) -> None:
    """`step()`; whatever it raises is said in the page's `section` (`Session.recover`)."""
    try:
        step()
    except Exception as error:
        session.recover(section, what, error)


class LiveGui:
    """A session served: its page (a viser server) and the loop thread, until `close()`."""

    def __init__(self, session: Session, host: str = "127.0.0.1", port: int = 8080) -> None:
        self.session = session
        self.page = Page(session, host, port)
        self.url: str = self.page.url
        """the page's address with its secret token"""
        self.failure: BaseException | None = None
        """what ended the loop thread, if not `close()`"""
        self._stop = threading.Event()
        self._loop = threading.Thread(target=self._serve, name="gui-loop", daemon=True)
        self._loop.start()

    def _serve(self) -> None:
        """The loop (until `close()`, or an error, kept in `failure`)."""
        try:
            self._loop_until_stopped()
        except BaseException as error:
            self.failure = error

    def _loop_until_stopped(self) -> None:
        """Apply the newest requests, step the agent on time, show what changed. Whatever
        escapes a step of it is said in the page and the loop goes on; only a page that fails
        to show `SHOW_FAILURES` times in a row ends it."""
        session, mailbox = self.session, self.page.mailbox
        due, failures = time.monotonic(), 0
        while not self._stop.is_set():
            mailbox.wait(due - time.monotonic() if session.playing else 0.1)
            session.apply(mailbox.take())
            guarded(session, "bandit", "taking in the background work", session.poll)
            now = time.monotonic()
            if session.playing and now >= due:
                guarded(session, "watch", "a step of the agent", session.tick)
                due += 1.0 / session.speed  # a late step is caught up, a backlog dropped
                if now - due > 1.0 / session.speed:
                    due = now
            elif not session.playing:
                due = now
            try:
                self.page.show(session)
                failures = 0
            except Exception as error:
                failures += 1
                if failures >= SHOW_FAILURES:
                    raise
                session.recover("watch", "showing the page", error)

    @property
    def alive(self) -> bool:
        """Whether the loop thread still runs (if not, and not closed: see `failure`)."""
        return self._loop.is_alive()

    def close(self) -> None:
        """Stop the loop, the bandit run (closing its recording) and the server."""
        self._stop.set()
        self._loop.join()
        self.session.close()
        self.page.stop()
