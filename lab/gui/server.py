"""`LiveGui`: a session served, its page (a viser server) and the loop thread between them.

Threads: viser's callbacks only leave the newest value asked for under a key in the page's
`Mailbox` (latest wins, no queue); the loop thread takes them, applies them to the `Session`,
steps the agent on time and pushes what changed to the page. A bandit run advances in a worker
thread of its own (`lab.gui.background_run.BackgroundRun`), and skills load in another, so
neither stalls the live view.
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
        self._stop = threading.Event()
        self._loop = threading.Thread(target=self._serve, name="gui-loop", daemon=True)
        self._loop.start()

    def _serve(self) -> None:
        """The loop: apply the newest requests, step the agent on time, show what changed."""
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
        """Whether the loop thread still runs."""
        return self._loop.is_alive()

    def close(self) -> None:
        """Stop the loop, the bandit run (closing its recording) and the server."""
        self._stop.set()
        self._loop.join()
        self.session.close()
        self.page.stop()
