"""`Mailbox`: what the page asked for, handed from viser's callback threads to the loop thread."""

from __future__ import annotations

import threading
from typing import Any


class Mailbox:
    """What the page asked for: the newest value under each key, taken all at once (no queue).

    A slider dragged through 50 values leaves only the last; `bump` counts presses instead,
    for a button whose every click counts (Step).
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._latest: dict[str, Any] = {}
        self._wake = threading.Event()

    def put(self, key: str, value: Any = True) -> None:
        """Leave `value` under `key`, replacing what was there (and moving the key last)."""
        with self._lock:
            self._latest.pop(key, None)  # re-inserted last: requests apply in the order made
            self._latest[key] = value
            self._wake.set()

    def bump(self, key: str) -> None:
        """Count one more press under `key`."""
        with self._lock:
            self._latest[key] = self._latest.get(key, 0) + 1
            self._wake.set()

    def take(self) -> dict[str, Any]:
        """Everything left since the last `take`, in the order it was asked for; empties it."""
        with self._lock:
            latest, self._latest = self._latest, {}
            self._wake.clear()
        return latest

    def wait(self, timeout: float) -> None:
        """Until something is put, or `timeout` seconds."""
        self._wake.wait(max(timeout, 0.0))
