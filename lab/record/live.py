"""Live viewing while a recording is written: Rerun's --connect, --spawn and --serve.

A command whose settings mix in `LiveSettings` streams each of its recordings to a viewer as
well as to its .rrd file (two sinks at once: the recording writers take `Live.url`):

    --connect [URL]   to a viewer or gRPC server already running (default: Rerun's own,
                      rerun+http://127.0.0.1:9876/proxy, where `rerun` with no arguments listens)
    --spawn           start the native viewer (where there is a display) and stream to it; one
                      already listening on --grpc-port is reused, and it stays open after the run
    --serve           start Rerun's gRPC server and web viewer, on 127.0.0.1 (another --host
                      warns), print the page's URL, and after the run keep serving until Ctrl-C

A viewer that goes away does not stop or slow the run: logging never waits on a sink, and a
flush that finds the viewer gone warns once and goes on with the file alone. A URL with nothing
listening is refused at start-up.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from dataclasses import dataclass, field
from types import TracebackType
from urllib.parse import quote, urlsplit

from lab.record.viewer import (
    HOST,
    check_free,
    has_display,
    rerun_binary,
    stop,
    stop_on_sigterm,
    wait_listening,
)

DEFAULT_URL = f"rerun+http://{HOST}:9876/proxy"
LIVE_FIELDS = ("connect", "spawn", "serve", "host", "serve_port", "grpc_port")
"""`LiveSettings`' fields: how a run was watched, not what it was (a stored command leaves
them out)."""


@dataclass(frozen=True)
class LiveSettings:
    """Where a command's recordings stream while they are written."""

    connect: str = field(default="", metadata={"const": DEFAULT_URL, "metavar": "URL"})
    """stream to a running Rerun viewer or server at this URL (--connect alone: the default
    viewer, rerun+http://127.0.0.1:9876/proxy)"""
    spawn: bool = False
    """start the native Rerun viewer (needs a display) and stream to it"""
    serve: bool = False
    """start Rerun's web viewer and its gRPC server, stream to them and print the page's URL;
    after the run they serve until Ctrl-C"""
    host: str = HOST
    """the address --serve listens on: loopback by default; any other warns (anyone who can
    reach it sees the run)"""
    serve_port: int = field(default=9090, metadata={"range": (1, 65535)})
    """port of the web viewer's page (--serve)"""
    grpc_port: int = field(default=9876, metadata={"range": (1, 65535)})
    """port of the gRPC server that --serve or --spawn starts"""

    def stream_url(self) -> str | None:
        """The gRPC URL the recordings stream to (None: to their files only)."""
        if self.connect:
            return self.connect
        if self.spawn:
            return f"rerun+http://{HOST}:{self.grpc_port}/proxy"
        if self.serve:
            return f"rerun+http://{self.reach()}:{self.grpc_port}/proxy"
        return None

    def reach(self) -> str:
        """Where --serve's servers are reached from this machine: --host, or loopback where
        --host is every interface."""
        return HOST if self.host in ("0.0.0.0", "::") else self.host

    def streaming(self) -> list[str]:
        """The flags given of --connect, --spawn and --serve."""
        flags = {"--connect": self.connect, "--spawn": self.spawn, "--serve": self.serve}
        return [name for name, on in flags.items() if on]

    def check_live(self) -> None:
        """ValueError (one line) for flags that cannot go together or cannot work here; the
        ports' ranges are checked with the command's other ranges."""
        chosen = self.streaming()
        if len(chosen) > 1:
            raise ValueError(
                f"choose one of --connect, --spawn and --serve, got {' '.join(chosen)}"
            )
        if self.connect:
            address(self.connect)
        if not self.host:
            raise ValueError("--host must be an address to serve on, e.g. 127.0.0.1")
        if self.serve and self.serve_port == self.grpc_port:
            raise ValueError(f"--serve-port and --grpc-port must differ, both are {self.grpc_port}")
        if self.spawn and not has_display():
            raise ValueError(
                "--spawn opens the native Rerun viewer, which needs a display (DISPLAY or"
                " WAYLAND_DISPLAY is unset): use --serve for the web viewer"
            )


def address(url: str) -> tuple[str, int]:
    """The (host, port) of a Rerun gRPC URL such as rerun+http://127.0.0.1:9876/proxy."""
    parts = urlsplit(url)
    try:
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme not in ("rerun", "rerun+http", "rerun+https") or not parts.hostname or not port:
        raise ValueError(f"--connect must be a Rerun URL such as {DEFAULT_URL}, got {url!r}")
    return parts.hostname, port


def listening(host: str, port: int) -> bool:
    """Whether something accepts TCP connections at host:port."""
    try:
        socket.create_connection((host, port), timeout=1.0).close()
    except OSError:
        return False
    return True


class Live:
    """What `LiveSettings` ask for: `start()` starts it, leaving the `with` block stops what it
    started (a spawned native viewer stays open); `url` is the gRPC URL the recordings stream
    to (None: to their files only)."""

    def __init__(self, settings: LiveSettings) -> None:
        self.settings = settings
        self.url: str | None = None
        self.page: str | None = None
        self.viewer: subprocess.Popen | None = None

    def __enter__(self) -> Live:
        return self

    def start(self) -> None:
        """Connect, spawn or serve, as the settings say (ValueError, one line, if it cannot)."""
        s = self.settings
        if s.connect:
            host, port = address(s.connect)
            if not listening(host, port):
                raise ValueError(
                    f"--connect {s.connect}: nothing listens at {host}:{port}; start a viewer"
                    " there first (rerun), or use --spawn or --serve"
                )
        elif s.spawn:
            if not listening(HOST, s.grpc_port):
                argv = [str(rerun_binary()), "--bind", HOST, "--port", str(s.grpc_port)]
                viewer = subprocess.Popen(argv, start_new_session=True)  # outlives the run
                wait_listening(viewer, [s.grpc_port])
        elif s.serve:
            self._serve()
        self.url = s.stream_url()

    def _serve(self) -> None:
        s = self.settings
        check_free("--grpc-port", s.grpc_port, s.reach())
        check_free("--serve-port", s.serve_port, s.reach())
        if s.host != HOST:
            print(
                f"warning: --host {s.host}: the Rerun web viewer and its gRPC server listen"
                " beyond this machine, unencrypted; anyone who can reach them sees the run",
                file=sys.stderr,
            )
        ports = ["--port", str(s.grpc_port), "--web-viewer-port", str(s.serve_port)]
        argv = [str(rerun_binary()), "--serve-web", "--bind", s.host, *ports]
        stop_on_sigterm()
        quiet = {**os.environ, "RUST_LOG": os.environ.get("RUST_LOG", "warn")}  # no INFO lines
        self.viewer = subprocess.Popen(argv, stdout=subprocess.DEVNULL, env=quiet)
        try:
            wait_listening(self.viewer, [s.serve_port, s.grpc_port], s.reach())
        except BaseException:
            stop(self.viewer)
            raise
        source = quote(f"rerun+http://{s.reach()}:{s.grpc_port}/proxy", safe="")
        self.page = f"http://{s.reach()}:{s.serve_port}/?url={source}"
        print(f"Rerun web viewer (pid {self.viewer.pid}): {self.page}", flush=True)

    def hold(self) -> None:
        """After the run: with --serve, serve its recordings until Ctrl-C (or SIGTERM)."""
        if self.viewer is None:
            return
        print(f"finished; the web viewer goes on serving at {self.page} until Ctrl-C", flush=True)
        try:
            self.viewer.wait()
        except KeyboardInterrupt:
            pass

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if self.viewer is not None:
            stop(self.viewer)
            self.viewer = None
