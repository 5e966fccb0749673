"""What the tests start on 127.0.0.1: free ports, a real Rerun gRPC server that saves what
streams in, and Debian's chromium driven by playwright."""

import shutil
import socket
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from playwright.sync_api import Browser, sync_playwright

from lab.record.viewer import rerun_binary


def free_ports(n: int) -> list[int]:
    """`n` distinct TCP ports free on 127.0.0.1 just now."""
    sockets = [socket.socket() for _ in range(n)]
    for s in sockets:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in sockets]
    for s in sockets:
        s.close()
    return ports


def receiver(env: dict[str, str], port: int, into: Path) -> subprocess.Popen:
    """A Rerun gRPC server on 127.0.0.1:`port` that saves whatever streams in to `into`; stop
    it with SIGINT."""
    argv = [str(rerun_binary()), "--save", str(into), "--bind", "127.0.0.1", "--port", str(port)]
    server = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    for line in server.stderr:  # it says when it listens
        if b"Listening for gRPC connections" in line:
            return server
    raise AssertionError(f"the receiving server exited with code {server.wait()}")


@contextmanager
def chromium(flags: list[str]) -> Iterator[Browser]:
    """Debian's chromium (never a browser playwright would download), launched with `flags`."""
    if shutil.which("chromium") is None:
        pytest.fail("Debian's chromium is needed: apt-get install -y chromium")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=shutil.which("chromium"), args=flags)
        yield browser
        browser.close()
