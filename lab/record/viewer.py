"""The Rerun viewer, started on this machine only: the bundled binary, on 127.0.0.1.

Where there is a display (DISPLAY or WAYLAND_DISPLAY set) the native viewer can open a file;
otherwise Rerun's bundled web viewer serves it on 127.0.0.1 (never on other interfaces): the page
on one port, the recording streamed to it by a gRPC server on another. Both are the real Rerun
binary inside the rerun-sdk package (`.venv/bin/rerun` is a Python wrapper around it), run as a
child process that `stop` ends.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import time
from collections.abc import Sequence
from pathlib import Path
from urllib.parse import quote

import rerun_cli

HOST = "127.0.0.1"
RRD_MAGIC = b"RRF2"
"""The first bytes of an .rrd file (Rerun 0.41)."""
START_TIMEOUT_S = 30.0


def rerun_binary() -> Path:
    """The Rerun binary bundled in the rerun-sdk package."""
    binary = Path(rerun_cli.__file__).with_name("rerun")
    if not binary.is_file():
        raise FileNotFoundError(f"the rerun-sdk package has no Rerun binary at {binary}")
    return binary


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def viewer_argv(paths: Sequence[str | Path], grpc_port: int, web_port: int | None) -> list[str]:
    """The Rerun command line that opens recordings, all in one viewer: natively, or as a web
    viewer on `web_port` when one is given."""
    for path in map(Path, paths):
        if not path.exists():
            raise FileNotFoundError(f"no such recording file: {path}")
        if not path.is_file() or path.suffix != ".rrd":
            raise ValueError(f"a recording is an .rrd file, got {path}")
        with path.open("rb") as file:
            if file.read(4) != RRD_MAGIC:
                raise ValueError(f"{path} is not a Rerun recording (it does not start as an .rrd)")
    files = [str(path) for path in paths]
    argv = [str(rerun_binary()), *files, "--bind", HOST, "--port", str(grpc_port)]
    if web_port is not None:
        argv += ["--web-viewer", "--web-viewer-port", str(web_port)]
    return argv


def web_url(web_port: int, grpc_port: int) -> str:
    """The web viewer's page, pointed at its gRPC server."""
    source = quote(f"rerun+http://{HOST}:{grpc_port}/proxy", safe="")
    return f"http://{HOST}:{web_port}/?url={source}"


def check_free(flag: str, port: int, host: str = HOST) -> None:
    """ValueError unless `port` can be listened on at 127.0.0.1."""
    with socket.socket() as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as error:
            raise ValueError(
                f"{flag} {port}: {host}:{port} is taken ({error.strerror}); choose another port"
            ) from None


def wait_listening(viewer: subprocess.Popen, ports: list[int], host: str = HOST) -> None:
    """Wait until the viewer accepts connections on every port (RuntimeError if it cannot)."""
    deadline = time.monotonic() + START_TIMEOUT_S
    for port in ports:
        while True:
            if viewer.poll() is not None:
                raise RuntimeError(
                    f"the Rerun viewer exited with code {viewer.returncode} before serving on"
                    f" {host}:{port} (its output is above)"
                )
            try:
                socket.create_connection((host, port), timeout=1.0).close()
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


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def stop_on_sigterm() -> None:
    """From now on SIGTERM stops this process as Ctrl-C does, so that the viewers and servers
    it started are stopped with it (by default SIGTERM ends Python at once, and they stay)."""
    signal.signal(signal.SIGTERM, _interrupt)
