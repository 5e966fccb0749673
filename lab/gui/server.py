"""`LiveGui`: a session served, its page (a viser server) and the loop thread between them.

Threads: viser's callbacks only leave the newest value asked for under a key in the page's
`Mailbox` (latest wins, no queue); the loop thread takes them, applies them to the `Session`,
steps the agent on time and pushes what changed to the page. A bandit run advances in a worker
thread of its own (`lab.gui.background_run.BackgroundRun`), and skills load in another, so
neither stalls the live view. A request the session refuses leaves a message in the page; an
error that escapes it ends the loop, and `failure` keeps it (`lab gui` then exits non-zero).
"""

from __future__ import annotations

import threading
import time

from lab.gui.page import Page
from lab.gui.session import Session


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
        """Apply the newest requests, step the agent on time, show what changed."""
        session, mailbox = self.session, self.page.mailbox
        due = time.monotonic()
        while not self._stop.is_set():
            mailbox.wait(due - time.monotonic() if session.playing else 0.1)
            session.apply(mailbox.take())
            session.poll()
            now = time.monotonic()
            if session.playing and now >= due:
                session.tick()
                due = max(due + 1.0 / session.speed, now)
            elif not session.playing:
                due = now
            self.page.show(session)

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
