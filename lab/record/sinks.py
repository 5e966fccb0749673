"""How the lab's recordings reach their files and viewers: ids, batching, flushing, compaction.

Every recording gets an id of its own (`new_recording_id`), so that runs of one name stay apart
in one viewer. What is logged reaches the file within FLUSH_SECONDS (the batcher's tick): a
killed process loses at most that. A flush waits at most VIEWER_WAIT_SECONDS for a viewer that
went away (`flush`), and the file is whole all the same. A finished file is compacted
(`compact`: Rerun's `rrd optimize` merges the many small chunks of a long run into few large
ones, a quarter smaller or more, and writes a footer; the runs a sweep closes together go through
one `rrd optimize`, a third of the time of one each).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import uuid
from pathlib import Path

import rerun as rr

from lab.record.viewer import rerun_binary

APP_ID = "composition-lab"
FLUSH_SECONDS = 0.5
"""The longest a logged row waits before it is written: what a SIGKILL may lose."""
CHUNK_BYTES = 8 << 20
"""A chunk is written early when it holds this much."""
VIEWER_WAIT_SECONDS = 5.0
"""How long a flush waits for a viewer that does not answer before it gives up on it."""


def new_recording_id(name: str) -> str:
    """A recording id of its own for a run named `name`: the name, then a random suffix."""
    return f"{name}-{uuid.uuid4().hex[:8]}"


def batcher(held: bool = False) -> rr.ChunkBatcherConfig:
    """Chunks written every FLUSH_SECONDS (or CHUNK_BYTES); `held`: only when flushed."""
    return rr.ChunkBatcherConfig(
        flush_tick=3600.0 if held else FLUSH_SECONDS, flush_num_bytes=CHUNK_BYTES
    )


def flush(stream: rr.RecordingStream, viewer: str | None) -> str | None:
    """Flush `stream` to its sinks. Streaming to the gRPC URL `viewer`, it waits for it at most
    VIEWER_WAIT_SECONDS and returns why it is gone, if it is (the file is flushed all the
    same); None when all went well."""
    try:
        stream.flush(timeout_sec=VIEWER_WAIT_SECONDS if viewer else 1e38)
    except RuntimeError as error:
        if not viewer:
            raise
        return str(error)
    return None


def compact(*paths: Path) -> None:
    """Rewrite the finished recordings `paths` in few large chunks (Rerun's `rrd optimize`, one
    process for all of a folder's: its directory mode, over links to them in a scratch folder
    beside them). Each output replaces its file only once whole, so a kill meanwhile leaves
    every file whole; a file Rerun cannot compact stays as it was, and a warning says why."""
    folders: dict[Path, list[Path]] = {}
    for path in paths:
        folders.setdefault(path.parent, []).append(path)
    for folder, files in folders.items():
        with tempfile.TemporaryDirectory(dir=folder, prefix=".compact-") as scratch:
            given, done = Path(scratch, "given"), Path(scratch, "done")
            given.mkdir()
            for path in files:
                _link(path, given / path.name)
            argv = [str(rerun_binary()), "rrd", "optimize", str(given), "-o", str(done)]
            ran = subprocess.run(argv, capture_output=True, text=True)
            said = ran.stderr.strip().splitlines()[-1:] or [f"exit code {ran.returncode}"]
            for path in files:
                out = done / path.name
                if ran.returncode == 0 and out.is_file():
                    os.replace(out, path)
                else:
                    print(f"warning: {path} was not compacted: {said[0]}", file=sys.stderr)


def _link(path: Path, to: Path) -> None:
    """`to` names the file `path` too (a hard link; a copy where the file system has none)."""
    try:
        os.link(path, to)
    except OSError:
        shutil.copyfile(path, to)
