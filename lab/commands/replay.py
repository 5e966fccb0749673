"""`lab replay`: open recordings (.rrd) in the Rerun viewer, on this machine only.

    lab replay recordings/NAME.rrd [MORE.rrd ...] [DIR ...] [--web] [--port 9090]
               [--grpc-port 9876]

Several files, or a sweep's directory (every *.rrd below it), open as one comparison
(`lab.record.compare`): every run's data below /runs/<its name>, their regret, mean return and
mean chosen weight overlaid, one colour and name a run, and their games side by side, each
titled with its run's name (one file opens with its own layout).

Where there is a display and --web is not given, the native viewer opens them; otherwise Rerun's
web viewer serves them on 127.0.0.1: the page on --port, fed by a gRPC server on --grpc-port,
and the URL to open is printed (`lab.record.viewer`). Ctrl-C or SIGTERM stops the viewer, and
its servers with it.
"""

from __future__ import annotations

import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from lab.commands.report import find_recordings
from lab.commands.settings import check_port
from lab.record.compare import comparison
from lab.record.viewer import (
    check_free,
    has_display,
    stop,
    stop_on_sigterm,
    viewer_argv,
    wait_listening,
    web_url,
)


@dataclass(frozen=True)
class ReplaySettings:
    """Settings of `lab replay`."""

    paths: tuple[str, ...] = field(default=(), metadata={"positional": True})
    """the recordings (.rrd) to open, or directories (every *.rrd below them, hidden folders
    skipped)"""
    port: int = 9090
    """port of the web viewer's page, on 127.0.0.1"""
    grpc_port: int = 9876
    """port of the viewer's gRPC server (the web viewer streams the recording from it)"""
    web: bool = False
    """use the web viewer even where there is a display"""

    def __post_init__(self) -> None:
        if not self.paths or not all(self.paths):
            raise ValueError("give the recording (.rrd) to open: lab replay FILE.rrd [MORE ...]")
        for flag, port in (("--port", self.port), ("--grpc-port", self.grpc_port)):
            check_port(flag, port)
        if self.port == self.grpc_port:
            raise ValueError(f"--port and --grpc-port must differ, both are {self.port}")


def recordings_of(paths: tuple[str, ...]) -> list[Path]:
    """The files named, and every *.rrd below the directories named (not in hidden folders), in
    order."""
    return [
        found
        for path in paths
        for found in (find_recordings((path,)) if Path(path).is_dir() else [Path(path)])
    ]


def main(settings: ReplaySettings) -> None:
    """Open recordings in the Rerun viewer (several: with their comparison)."""
    web = settings.web or not has_display()
    files = recordings_of(settings.paths)
    viewer_argv(files, settings.grpc_port, None)  # refuses what is not a recording, at once
    check_free("--grpc-port", settings.grpc_port)
    if web:
        check_free("--port", settings.port)
    stop_on_sigterm()
    with tempfile.TemporaryDirectory(prefix="lab-replay-") as scratch:
        if len(files) > 1:
            compared = Path(scratch) / "comparison.rrd"
            names = comparison(files, compared)
            print(f"comparing {len(names)} runs side by side: {', '.join(names)}", flush=True)
            files = [compared]
        serve(files, settings, web)


def serve(files: list[Path], settings: ReplaySettings, web: bool) -> None:
    """Run the viewer on `files` until it exits, Ctrl-C or SIGTERM."""
    argv = viewer_argv(files, settings.grpc_port, settings.port if web else None)
    viewer = subprocess.Popen(argv)
    try:
        if web:
            wait_listening(viewer, [settings.port, settings.grpc_port])
            url = web_url(settings.port, settings.grpc_port)
            print(f"Rerun web viewer (pid {viewer.pid}): {url}", flush=True)
        else:
            opened = ", ".join(map(str, files))
            print(f"Rerun viewer (pid {viewer.pid}) opened {opened}", flush=True)
        print("Ctrl-C stops it.", flush=True)
        code = viewer.wait()
        if code > 0:  # its own error; a signal (Ctrl-C reaches it too) gives a negative code
            raise RuntimeError(f"the Rerun viewer exited with code {code} (its output is above)")
    except KeyboardInterrupt:
        pass
    finally:
        stop(viewer)
    print("Rerun viewer stopped.", flush=True)
