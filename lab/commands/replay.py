"""`lab replay`: open recordings (.rrd) in the Rerun viewer, on this machine only.

    lab replay recordings/NAME.rrd [MORE.rrd ...] [DIR ...] [--web] [--port 9090]
               [--grpc-port 9876]

Several files, or a sweep's directory (every *.rrd below it), open in one viewer, each run a
recording of its own, listed by its name. Where there is a display and --web is not given, the
native viewer opens them; otherwise Rerun's web viewer serves them on 127.0.0.1: the page on
--port, fed by a gRPC server on --grpc-port, and the URL to open is printed
(`lab.record.viewer`). Ctrl-C or SIGTERM stops the viewer, and its servers with it.
"""

from __future__ import annotations

import signal
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from lab.commands.report import find_recordings
from lab.commands.settings import check_port
from lab.record.viewer import (
    check_free,
    has_display,
    stop,
    viewer_argv,
    wait_listening,
    web_url,
)


@dataclass(frozen=True)
class ReplaySettings:
    """Settings of `lab replay`."""

    paths: tuple[str, ...] = field(default=(), metadata={"positional": True})
    """the recordings (.rrd) to open, or directories (every *.rrd below them)"""
    port: int = 9090
    """port of the web viewer's page, on 127.0.0.1"""
    grpc_port: int = 9876
    """port of the viewer's gRPC server (the web viewer streams the recording from it)"""
    web: bool = False
    """use the web viewer even where there is a display"""

    def __post_init__(self) -> None:
        if not self.paths:
            raise ValueError("give the recording (.rrd) to open: lab replay FILE.rrd [MORE ...]")
        for flag, port in (("--port", self.port), ("--grpc-port", self.grpc_port)):
            check_port(flag, port)
        if self.port == self.grpc_port:
            raise ValueError(f"--port and --grpc-port must differ, both are {self.port}")


def recordings_of(paths: tuple[str, ...]) -> list[Path]:
    """The files named, and every *.rrd below the directories named, in order."""
    return [
        found
        for path in paths
        for found in (find_recordings((path,)) if Path(path).is_dir() else [Path(path)])
    ]


def stop_on_sigterm(signum: int, frame: object) -> None:
    """SIGTERM stops `lab replay` as Ctrl-C does: the viewer it started goes with it."""
    raise KeyboardInterrupt


def main(settings: ReplaySettings) -> None:
    """Open recordings in the Rerun viewer."""
    web = settings.web or not has_display()
    files = recordings_of(settings.paths)
    argv = viewer_argv(files, settings.grpc_port, settings.port if web else None)
    check_free("--grpc-port", settings.grpc_port)
    if web:
        check_free("--port", settings.port)
    signal.signal(signal.SIGTERM, stop_on_sigterm)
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
