"""How the lab's recordings reach their files and viewers: ids, batching, flushing, compaction.

Every recording gets an id of its own (`new_recording_id`), so that runs of one name stay apart
in one viewer. What is logged reaches the file within FLUSH_SECONDS (the batcher's tick): a
killed process loses at most that. A flush waits at most VIEWER_WAIT_SECONDS for a viewer that
went away (`flush`), and the file is whole all the same. A finished file is compacted
(`compact`: Rerun's `rrd optimize` merges the many small chunks of a long run into few large
ones, a quarter smaller or more, and writes a footer; the runs a sweep closes together go through
one `rrd optimize`, a third of the time of one each, and one at a time where that fails).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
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


SCRATCH_PREFIX = ".compact-"
"""The scratch folder of a compaction, beside its files (hidden: reports and replays skip it)."""
STALE_SECONDS = 3600.0
"""A scratch folder this old was left by a compaction a kill cut short: the next removes it."""


def compact(*paths: Path) -> None:
    """Rewrite the finished recordings `paths` in few large chunks (Rerun's `rrd optimize`).

    A folder's files go through one process (its directory mode, over hard links to them in a
    scratch folder beside them); where that cannot be done for all of them (no hard links, a
    file Rerun cannot read), through one process each. Each output replaces its file only once
    whole, so a kill meanwhile leaves every file whole; a file Rerun cannot compact stays as it
    was, and a warning says why.
    """
    folders: dict[Path, list[Path]] = {}
    for path in dict.fromkeys(paths):
        folders.setdefault(path.parent, []).append(path)
    for folder, files in folders.items():
        _remove_stale_scratch(folder)
        if len(files) == 1 or not _compact_together(folder, files):
            for path in files:
                _compact_one(path)


def _compact_together(folder: Path, files: list[Path]) -> bool:
    """All `files` (of `folder`) through one `rrd optimize`; False where that failed for any,
    the files then as they were, or some of them compacted."""
    try:
        with tempfile.TemporaryDirectory(dir=folder, prefix=SCRATCH_PREFIX) as scratch:
            given, done = Path(scratch, "given"), Path(scratch, "done")
            given.mkdir()
            names = [f"{k}.rrd" for k in range(len(files))]  # its directory mode reads *.rrd
            for path, name in zip(files, names, strict=True):
                os.link(path, given / name)
            argv = [str(rerun_binary()), "rrd", "optimize", str(given), "-o", str(done)]
            ran = subprocess.run(argv, capture_output=True, text=True)
            outputs = [done / name for name in names]
            if ran.returncode != 0 or not all(out.is_file() for out in outputs):
                return False
            for out, path in zip(outputs, files, strict=True):
                os.replace(out, path)
    except OSError:
        return False
    return True


def _compact_one(path: Path) -> None:
    """`path` through an `rrd optimize` of its own, into a file beside it that replaces it."""
    beside = path.with_name(path.name + ".compact")
    argv = [str(rerun_binary()), "rrd", "optimize", str(path), "-o", str(beside)]
    done = subprocess.run(argv, capture_output=True, text=True)
    if done.returncode == 0 and beside.is_file():
        os.replace(beside, path)
        return
    beside.unlink(missing_ok=True)
    said = done.stderr.strip().splitlines()[-1:] or [f"exit code {done.returncode}"]
    print(f"warning: {path} was not compacted: {said[0]}", file=sys.stderr)


def _remove_stale_scratch(folder: Path) -> None:
    """Remove the scratch folders in `folder` older than STALE_SECONDS (a kill left them)."""
    now = time.time()
    for scratch in folder.glob(f"{SCRATCH_PREFIX}*"):
        with contextlib.suppress(OSError):
            if scratch.is_dir() and now - scratch.stat().st_mtime > STALE_SECONDS:
                shutil.rmtree(scratch, ignore_errors=True)
