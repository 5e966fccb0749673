"""The files and directories a command writes: one writer at a time, and no silent overwrite.

    with writing(path):          # the lock PATH.lock, beside it, while the block runs
        ...
    check_new(path, force)       # ValueError if PATH exists and --force was not given

A lock is an exclusive `flock` on PATH.lock holding the writer's process id: a second writer is
refused at once with a line naming that process; a lock whose process died is free (the kernel
drops a process's flocks with it), and the file goes when its writer is done.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path


def lock_path(path: Path) -> Path:
    return path.with_name(path.name + ".lock")


@contextlib.contextmanager
def writing(path: str | Path) -> Iterator[None]:
    """Hold PATH's lock while the block runs (ValueError naming the holder if another has it)."""
    lock = lock_path(Path(path))
    lock.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 64).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise ValueError(
                f"{path} is being written by another process (pid {holder}); wait for it to "
                "end, or choose another output"
            ) from None
        try:  # the lock is ours unless its file was removed or replaced meanwhile
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        lock.unlink(missing_ok=True)
        os.close(fd)


def check_new(path: str | Path, force: bool, flag: str = "--out", other: str = "file") -> None:
    """ValueError if `path` exists and `force` is not set."""
    if Path(path).exists() and not force:
        raise ValueError(f"{path} exists: --force overwrites it, or {flag} names another {other}")
