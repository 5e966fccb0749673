"""`lab replay`: open a recording (.rrd) in the Rerun viewer, on this machine only.

    lab replay recordings/NAME.rrd [--web] [--port 9090] [--grpc-port 9876]

Where there is a display and --web is not given, the native viewer opens the file; otherwise
Rerun's web viewer serves it on 127.0.0.1: the page on --port, fed by a gRPC server on
--grpc-port, and the URL to open is printed (`lab.record.viewer`). Ctrl-C stops the viewer.
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass, field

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

    path: str = field(default="", metadata={"positional": True})
    """the recording (.rrd) to open"""
    port: int = 9090
    """port of the web viewer's page, on 127.0.0.1"""
    grpc_port: int = 9876
    """port of the viewer's gRPC server (the web viewer streams the recording from it)"""
    web: bool = False
    """use the web viewer even where there is a display"""

    def __post_init__(self) -> None:
        if not self.path:
            raise ValueError("give the recording (.rrd) to open: lab replay FILE.rrd")
        for flag, port in (("--port", self.port), ("--grpc-port", self.grpc_port)):
            check_port(flag, port)
        if self.port == self.grpc_port:
            raise ValueError(f"--port and --grpc-port must differ, both are {self.port}")


def main(settings: ReplaySettings) -> None:
    """Open a recording in the Rerun viewer."""
    web = settings.web or not has_display()
    argv = viewer_argv(settings.path, settings.grpc_port, settings.port if web else None)
    check_free("--grpc-port", settings.grpc_port)
    if web:
        check_free("--port", settings.port)
    viewer = subprocess.Popen(argv)
    try:
        if web:
            wait_listening(viewer, [settings.port, settings.grpc_port])
            url = web_url(settings.port, settings.grpc_port)
            print(f"Rerun web viewer (pid {viewer.pid}): {url}", flush=True)
        else:
            print(f"Rerun viewer (pid {viewer.pid}) opened {settings.path}", flush=True)
        print("Ctrl-C stops it.", flush=True)
        code = viewer.wait()
        if code > 0:  # its own error; a signal (Ctrl-C reaches it too) gives a negative code
            raise RuntimeError(f"the Rerun viewer exited with code {code} (its output is above)")
    except KeyboardInterrupt:
        pass
    finally:
        stop(viewer)
    print("Rerun viewer stopped.", flush=True)
