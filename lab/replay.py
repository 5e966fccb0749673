"""`lab replay`: open a recording (.rrd) in the Rerun viewer, on this machine only.

    lab replay recordings/NAME.rrd [--web] [--port 9090] [--grpc-port 9876]

Where there is a display (DISPLAY or WAYLAND_DISPLAY set) and --web is not given, the native
viewer opens the file. Otherwise Rerun's bundled web viewer serves it on 127.0.0.1 (never on
other interfaces): the page on --port, the recording streamed to it by a gRPC server on
--grpc-port; the URL to open is printed. Both run the real Rerun binary inside the rerun-sdk
package (`.venv/bin/rerun` is a Python wrapper around it), as a child process that Ctrl-C stops.
"""

from __future__ import annotations

import os
import socket
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

import rerun_cli

HOST = "127.0.0.1"
START_TIMEOUT_S = 30.0


@dataclass(frozen=True)
class ReplayCommand:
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
            if not 1 <= port <= 65535:
                raise ValueError(f"{flag} must be a port in 1..65535, got {port}")
        if self.port == self.grpc_port:
            raise ValueError(f"--port and --grpc-port must differ, both are {self.port}")


def replay(command: ReplayCommand) -> None:
    """Open a recording in the Rerun viewer."""
    web = command.web or not has_display()
    argv = viewer_argv(command, web)
    check_free("--grpc-port", command.grpc_port)
    if web:
        check_free("--port", command.port)
    viewer = subprocess.Popen(argv)
    try:
        if web:
            wait_listening(viewer, [command.port, command.grpc_port])
            print(f"Rerun web viewer (pid {viewer.pid}): {web_url(command)}", flush=True)
        else:
            print(f"Rerun viewer (pid {viewer.pid}) opened {command.path}", flush=True)
        print("Ctrl-C stops it.", flush=True)
        code = viewer.wait()
        if code > 0:  # its own error; a signal (Ctrl-C reaches it too) gives a negative code
            raise RuntimeError(f"the Rerun viewer exited with code {code} (its output is above)")
    except KeyboardInterrupt:
        pass
    finally:
        stop(viewer)
    print("Rerun viewer stopped.", flush=True)


def rerun_binary() -> Path:
    """The Rerun binary bundled in the rerun-sdk package."""
    binary = Path(rerun_cli.__file__).with_name("rerun")
    if not binary.is_file():
        raise FileNotFoundError(f"the rerun-sdk package has no Rerun binary at {binary}")
    return binary


def viewer_argv(command: ReplayCommand, web: bool) -> list[str]:
    """The Rerun command line that opens the recording, natively or as a web viewer."""
    path = Path(command.path)
    if not path.exists():
        raise FileNotFoundError(f"no such recording file: {command.path}")
    if not path.is_file() or path.suffix != ".rrd":
        raise ValueError(f"a recording is an .rrd file, got {command.path}")
    argv = [str(rerun_binary()), str(path), "--bind", HOST, "--port", str(command.grpc_port)]
    if web:
        argv += ["--web-viewer", "--web-viewer-port", str(command.port)]
    return argv


def web_url(command: ReplayCommand) -> str:
    """The web viewer's page, pointed at its gRPC server."""
    source = quote(f"rerun+http://{HOST}:{command.grpc_port}/proxy", safe="")
    return f"http://{HOST}:{command.port}/?url={source}"


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def check_free(flag: str, port: int) -> None:
    """ValueError unless `port` can be listened on at 127.0.0.1."""
    with socket.socket() as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((HOST, port))
        except OSError as error:
            raise ValueError(
                f"{flag} {port}: {HOST}:{port} is taken ({error.strerror}); choose another port"
            ) from None


def wait_listening(viewer: subprocess.Popen, ports: list[int]) -> None:
    """Wait until the viewer accepts connections on every port (RuntimeError if it cannot)."""
    deadline = time.monotonic() + START_TIMEOUT_S
    for port in ports:
        while True:
            if viewer.poll() is not None:
                raise RuntimeError(
                    f"the Rerun viewer exited with code {viewer.returncode} before serving on"
                    f" {HOST}:{port} (its output is above)"
                )
            try:
                socket.create_connection((HOST, port), timeout=1.0).close()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise RuntimeError(
                        f"the Rerun viewer did not serve on {HOST}:{port} in {START_TIMEOUT_S} s"
                    ) from None
                time.sleep(0.05)


def stop(viewer: subprocess.Popen) -> None:
    """End the viewer process: politely, then by force after 5 s."""
    if viewer.poll() is None:
        viewer.terminate()
        try:
            viewer.wait(timeout=5)
        except subprocess.TimeoutExpired:
            viewer.kill()
            viewer.wait()
