"""The Ray executor of a sweep: each group of runs (`lab.loop.sweep.Group`) as a Ray task, on a
local Ray instance or a cluster that shares the output directory.

Whoever joins a Ray instance runs code as its user. Ray 2.61 asks a token by default (the
user's ~/.ray/auth_token, made by the first local instance; RAY_AUTH_MODE=disabled, or an older
Ray, asks none), but it listens on every interface. So:

- The local instance (no `--address`) listens on 127.0.0.1 only, every socket of every process
  (measured by tests/test_ray.py). Ray binds its servers (GCS, raylet and object manager, each
  worker's and driver's gRPC server, the runtime-env and dashboard agents, metrics) to all
  interfaces unless the node's address is loopback, and swaps a loopback node address for the
  host's unless RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 (its single-machine mode, the default on
  macOS and Windows). `local_instance` starts the instance so, in a keeper process of its own
  (`keep_local_instance`), and this driver joins it at its 127.0.0.1 address (`joined`).
- Nothing of it outlives the driver, even one killed by SIGKILL: the keeper leads a session of
  its own (no Ctrl-C reaches it from the terminal), adopts every orphan of the instance
  (PR_SET_CHILD_SUBREAPER) and reads a pipe from the driver; when the pipe ends (the driver
  closed it, or died) it stops Ray, kills whatever of it is left (SIGTERM, then SIGKILL) and
  removes the instance's temporary directory.
- A cluster's `--address` is checked first (`check_address`): not HOST:PORT, a host that does
  not resolve, nothing answering there, no Ray GCS answering, or a token refused is one line
  (ValueError) within seconds, where `ray.init` would retry for minutes. A driver that joins a
  cluster serves its own gRPC port on all interfaces, as the cluster's processes do.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, TYPE_CHECKING

if TYPE_CHECKING:  # `lab.loop.sweep` loads torch: the keeper process needs none of it
    from lab.loop.results import RunResult
    from lab.loop.sweep import Group

LOOPBACK = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
"""Ray's single-machine mode: the node's address is 127.0.0.1, so every Ray server binds there."""
EXPECTED = "expected HOST:PORT of a running Ray cluster's head, as `ray start --head` prints it"
PROBE_S = 3.0
"""How long `check_address` waits for a name to resolve, a connection, and the GCS's answer."""
START_S = 120.0
"""How long the local instance may take to start (a few seconds on an idle machine)."""
STOP_S = 3.0
"""How long the keeper waits after SIGTERM before it SIGKILLs what is left."""
PR_SET_CHILD_SUBREAPER = 36


def ray_execute(
    jobs: list[Group], address: str, advanced: Callable[[str, int], None]
) -> list[RunResult]:
    """Each group as a Ray task (on a local Ray instance, or the cluster at `address`); the
    tasks tell their progress through a Ray queue, at most a few times a second each."""
    import ray
    from ray.util.queue import Queue

    from lab.loop.sweep import Group, run_group

    with connected(address):
        queue = Queue()

        def task(group: Group) -> list[RunResult]:
            told = [0.0]

            def tell(name: str, t: int) -> None:
                if time.monotonic() - told[0] > 0.25 or t == group.settings.iterations:
                    queue.put((name, t))
                    told[0] = time.monotonic()

            return run_group(group, tell)

        remote = ray.remote(num_cpus=1)(task)
        pending = [
            remote.remote(Group(j.name, j.specs, j.directory.absolute(), j.settings, j.config))
            for j in jobs
        ]
        waiting = list(pending)
        while waiting:
            _, waiting = ray.wait(waiting, timeout=0.25)
            while not queue.empty():
                advanced(*queue.get())
        while not queue.empty():
            advanced(*queue.get())
        return [result for results in ray.get(pending) for result in results]


@contextlib.contextmanager
def connected(address: str = "") -> Iterator[None]:
    """This process as a Ray driver: of the cluster at `address` (checked first), or of a
    local instance on 127.0.0.1 that ends with this process."""
    if address:
        check_address(address)
        with joined(address):
            yield
        return
    with local_instance() as gcs, joined(gcs):
        yield


@contextlib.contextmanager
def joined(address: str) -> Iterator[None]:
    """`ray.init(address)` for the block. A loopback address is kept as it is: Ray would
    read it as "this host" and dial the host's address, where a loopback instance (such as
    `local_instance`'s) does not listen; in its single-machine mode it keeps 127.0.0.1."""
    import ray
    import ray._private.ray_constants as ray_constants

    host = address.rsplit(":", 1)[0].strip("[]")
    cluster_mode = ray_constants.ENABLE_RAY_CLUSTER
    if host in ("127.0.0.1", "::1", "localhost"):
        ray_constants.ENABLE_RAY_CLUSTER = False
    try:
        ray.init(address=address, log_to_driver=False)
        try:
            yield
        finally:
            ray.shutdown()
    finally:
        ray_constants.ENABLE_RAY_CLUSTER = cluster_mode


def check_address(address: str) -> None:
    """Refuse, within seconds and in one line, an address where no Ray cluster's head answers:
    not HOST:PORT, a host that does not resolve, nothing listening, or no Ray GCS there."""
    where = f"--address {address}"
    if address.startswith("ray://"):
        raise ValueError(f"{where}: Ray Client (ray://) addresses are not supported; {EXPECTED}")
    match = re.fullmatch(r"\[([0-9A-Fa-f:.]+)\]:(\d{1,5})|([^\s:/\[\]@]+):(\d{1,5})", address)
    if match is None or not 1 <= int(match[2] or match[4]) <= 65535:
        raise ValueError(f"--address {address!r} is not HOST:PORT; {EXPECTED}")
    host, port = match[1] or match[3], int(match[2] or match[4])
    found = within(PROBE_S, socket.getaddrinfo, host, port, type=socket.SOCK_STREAM)
    if not isinstance(found, list):
        why = "timed out" if found is None else found
        raise ValueError(f"{where}: the host {host} does not resolve ({why}); {EXPECTED}")
    why: object = "no address"
    for family, kind, proto, _, sockaddr in found[:3]:  # localhost: ::1, then 127.0.0.1
        with socket.socket(family, kind, proto) as probe:
            probe.settimeout(PROBE_S)
            try:
                probe.connect(sockaddr)
                break
            except OSError as error:
                why = "timed out" if isinstance(error, TimeoutError) else error.strerror or error
    else:
        raise ValueError(f"{where}: nothing answers there ({why}); {EXPECTED}")
    # Something listens; is it a GCS? Ray's own client asks, as `ray.init` would next (which
    # would retry for minutes), after the same check that this driver has a token if it needs
    # one (Ray 2.61's default: RAY_AUTH_MODE=token, the token in ~/.ray/auth_token).
    import ray.exceptions

    refused = getattr(ray.exceptions, "AuthenticationError", ())
    try:
        from ray._private.authentication.authentication_token_setup import (
            ensure_token_if_auth_enabled,
        )
    except ImportError:  # a Ray without tokens
        pass
    else:
        try:
            ensure_token_if_auth_enabled(None, create_token_if_missing=False)
        except refused as error:
            raise ValueError(f"{where}: {first_line(error)}") from None
    error, why = ask_gcs(address)
    if error == "AuthenticationError":
        raise ValueError(f"{where}: the Ray GCS there refused this driver: {why}")
    if error:
        raise ValueError(f"{where}: what answers there is not a Ray GCS ({why}); {EXPECTED}")


GCS_QUESTION = """\
import sys
import ray._raylet
print(flush=True)
try:
    ray._raylet.GcsClient(address=sys.argv[1])
except Exception as error:
    lines = str(error).strip().splitlines() or [type(error).__name__]
    print(type(error).__name__, lines[0], sep="\\t", flush=True)
"""
"""A child's question to the GCS at argv[1]: a line once Ray is imported, then nothing if the
GCS answered, else the error's class and first line."""


def ask_gcs(address: str) -> tuple[str, str]:
    """Ask the GCS at `address` from a child process: ("", "") if it answered within PROBE_S,
    else the error's class and why (("timeout", "no answer") if it said nothing). Ray's client
    never gives up on a listener that does not answer, and says so on stderr after 5 s: in a
    child killed with it, nothing of it reaches this process's stderr or outlives the check."""
    child = subprocess.Popen(
        [sys.executable, "-c", GCS_QUESTION, address],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        child.stdout.readline()  # Ray is imported: the question starts
        said, _ = child.communicate(timeout=PROBE_S)
    except subprocess.TimeoutExpired:
        child.kill()
        child.communicate()
        return "timeout", "no answer"
    error, _, why = said.strip().partition("\t")
    if not error and child.returncode:
        return "exit", f"the question to it ended with exit code {child.returncode}"
    return error, why


def first_line(error: BaseException) -> str:
    return (str(error).strip().splitlines() or [type(error).__name__])[0]


def within(seconds: float, call: Callable[..., object], *args: object, **kwargs: object) -> object:
    """`call(*args, **kwargs)` in a thread: what it returned or raised (an Exception), or None
    if it had not ended after `seconds` (it then runs on, in a daemon thread)."""
    ended: list[object] = []

    def run() -> None:
        try:
            ended.append(call(*args, **kwargs))
        except Exception as error:
            ended.append(error)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    return ended[0] if ended else None


@contextlib.contextmanager
def local_instance() -> Iterator[str]:
    """A Ray instance on 127.0.0.1, kept by a process of its own (`keep_local_instance`),
    gone with everything it started when this block ends or this process dies; its GCS
    address, to join with `joined`."""
    temp = tempfile.mkdtemp(prefix="lab-ray-")
    root = str(Path(__file__).resolve().parents[2])  # where `lab` is, for the keeper and tasks
    path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)
    env = {**os.environ, **LOOPBACK, "PYTHONPATH": path}
    code = "from lab.loop.ray_executor import keep_local_instance; keep_local_instance()"
    with tempfile.TemporaryFile() as log:
        keeper = subprocess.Popen(
            [sys.executable, "-c", code, temp],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=log,
            env=env,
            start_new_session=True,  # no Ctrl-C from the terminal: this driver stops it
        )
        assert keeper.stdin is not None and keeper.stdout is not None
        try:
            yield read_address(keeper, keeper.stdout, log)
        finally:
            with contextlib.suppress(OSError):
                keeper.stdin.close()  # the keeper's signal to stop Ray
            try:
                keeper.wait(timeout=4 * STOP_S + 10)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(keeper.pid, signal.SIGKILL)
                keeper.wait()
            keeper.stdout.close()
            shutil.rmtree(temp, ignore_errors=True)


def read_address(keeper: subprocess.Popen, stdout: IO[bytes], log: IO[bytes]) -> str:
    """The GCS address the keeper prints once its Ray instance is up; RuntimeError with the
    last line it logged if it ends first, or takes more than `START_S`."""
    deadline = time.monotonic() + START_S
    line = b""
    while not line.endswith(b"\n"):
        left = deadline - time.monotonic()
        if left <= 0:
            raise RuntimeError(f"the local Ray instance is not up after {START_S:.0f} s")
        if select.select([stdout], [], [], min(left, 0.5))[0]:
            chunk = os.read(stdout.fileno(), 256)
            line += chunk
            if chunk:
                continue
        elif keeper.poll() is None:
            continue
        with contextlib.suppress(subprocess.TimeoutExpired):
            keeper.wait(timeout=4 * STOP_S + 10)
        log.seek(0)
        lines = [s.strip() for s in log.read().decode(errors="replace").splitlines() if s.strip()]
        why = lines[-1] if lines else f"exit status {keeper.returncode}"
        raise RuntimeError(f"the local Ray instance did not start: {why}")
    return line.decode().strip()


def keep_local_instance() -> None:
    """The keeper's process (`local_instance` starts it, with `LOOPBACK` set and its temporary
    directory as its argument): start a Ray instance, print its GCS address, and when stdin
    ends (the driver closed it, or died) stop the instance and everything it started."""
    temp = sys.argv[1]
    with contextlib.suppress(OSError):
        os.setsid()  # already done by `local_instance`; `ours` needs this session to be ours
    out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # whatever Ray prints goes to the log, not into the address pipe
    if sys.platform.startswith("linux"):  # orphans of the instance become this process's
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)

    def stop(signum: int, frame: object) -> None:
        raise SystemExit(1)

    signal.signal(signal.SIGTERM, stop)
    try:
        import ray

        ray.init(address="local", include_dashboard=False, log_to_driver=False, _temp_dir=temp)
        out.write(ray.get_runtime_context().gcs_address + "\n")
        out.close()
        while sys.stdin.buffer.read(65536):
            pass
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        try:
            if "ray" in sys.modules:
                sys.modules["ray"].shutdown()
        finally:
            kill_the_rest()
            shutil.rmtree(temp, ignore_errors=True)


def kill_the_rest() -> None:
    """SIGTERM every process of this session and every child of this process (orphans come
    here), SIGKILL what is left after `STOP_S`, and reap them, until none is left."""
    if not sys.platform.startswith("linux"):
        return
    deadline = time.monotonic() + STOP_S
    termed: set[int] = set()
    while time.monotonic() < deadline + STOP_S:
        with contextlib.suppress(ChildProcessError):
            while os.waitpid(-1, os.WNOHANG)[0]:
                pass
        left = ours()
        if not left:
            return
        late = time.monotonic() > deadline
        for pid in left:
            if late or pid not in termed:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.kill(pid, signal.SIGKILL if late else signal.SIGTERM)
                termed.add(pid)
        time.sleep(0.05)


def ours() -> list[int]:
    """The live processes (not zombies) that are children of this process, or of the session
    it leads (none if it leads none: then the session is someone else's)."""
    me = os.getpid()
    session = me if os.getsid(0) == me else -1
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == me:
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()  # state, ppid, pgrp, session, ...
        if fields[0] not in "ZX" and (int(fields[1]) == me or int(fields[3]) == session):
            found.append(int(entry))
    return found
