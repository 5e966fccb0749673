"""`lab sweep --executor ray` and the network: what its Ray instance exposes, that nothing of
it outlives the driver, and that a bad `--address` is refused at once. Real Ray, real sockets.

- During a sweep, every listening socket of every process of its local Ray instance (and of the
  driver) is on 127.0.0.1, and none of their ports answers on the machine's other addresses;
  after SIGKILL of the driver, within seconds none of those processes is alive or listening.
- A bad `--address` is refused within seconds (one line, exit 2, from the command); a good one
  joins the cluster there, and leaving a local instance leaves none of its processes.
"""

import ipaddress
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")
psutil = pytest.importorskip("psutil")

from lab.loop.ray_executor import check_address, connected, local_instance  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ARGS = [
    "--algorithms", "hoo", "linucb", "--settings", "1", "--seeds", "0", "--skills", "oracle",
    "--truth-layouts", "20", "--max-steps", "100", "--frames-every", "0", "--no-progress",
    "--executor", "ray",
]  # fmt: skip
LONG = [*ARGS, "--iterations", "100000", "--checkpoint-every", "5"]
"""A sweep that runs until it is stopped: both Ray tasks checkpoint every 5 iterations."""


def start(out: Path, *args: str) -> subprocess.Popen:
    """`lab sweep ... --out OUT` in a process of its own; its stderr in OUT.stderr."""
    command = [sys.executable, "-m", "lab", "sweep", *args, "--out", str(out)]
    with (out.parent / f"{out.name}.stderr").open("w") as stderr:
        return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=stderr, cwd=ROOT)


def running(sweep: subprocess.Popen, out: Path) -> list[psutil.Process]:
    """Once both Ray tasks have checkpointed: the driver and every process under it."""
    deadline = time.monotonic() + 120
    checkpoints = [out / "checkpoints" / f"{name}.json" for name in ("hoo", "linucb")]
    while not all(c.exists() for c in checkpoints):
        assert sweep.poll() is None, (out.parent / f"{out.name}.stderr").read_text()
        assert time.monotonic() < deadline, "the sweep's tasks did not start"
        time.sleep(0.05)
    driver = psutil.Process(sweep.pid)
    return [driver, *driver.children(recursive=True)]


def listening(processes: list[psutil.Process]) -> list[tuple[str, int, str]]:
    """(address, port, process name) of every listening TCP socket and every unconnected UDP
    socket of the processes."""
    found = []
    for process in processes:
        with_name = process.name()
        for c in process.net_connections(kind="inet"):
            if c.status == psutil.CONN_LISTEN or (c.type == socket.SOCK_DGRAM and not c.raddr):
                found.append((c.laddr.ip, c.laddr.port, with_name))
    return found


def loopback(ip: str) -> bool:
    address = ipaddress.ip_address(ip.split("%")[0])
    mapped = getattr(address, "ipv4_mapped", None)
    return (mapped or address).is_loopback


def other_addresses() -> list[str]:
    """This machine's addresses other than loopback (IPv4, and global IPv6)."""
    found = []
    for addresses in psutil.net_if_addrs().values():
        for a in addresses:
            if a.family == socket.AF_INET and not loopback(a.address):
                found.append(a.address)
            elif a.family == socket.AF_INET6 and ipaddress.ip_address(a.address).is_global:
                found.append(a.address)
    return found


def answers(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=1):
            return True
    except OSError:
        return False


def alive(processes: list[psutil.Process]) -> list[str]:
    left = []
    for p in processes:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                left.append(f"{p.pid} {p.name()}")
        except psutil.NoSuchProcess:
            pass
    return left


def keeper_directory(processes: list[psutil.Process]) -> Path:
    """The temporary directory of the local Ray instance (its keeper's argument)."""
    for p in processes:
        command = p.cmdline()
        if any("keep_local_instance" in part for part in command):
            return Path(command[-1])
    raise AssertionError("no keeper process")


def test_the_local_instance_listens_on_loopback_only_and_dies_with_its_driver(tmp_path):
    sweep = start(tmp_path / "sweep", *LONG)
    try:
        processes = running(sweep, tmp_path / "sweep")
        names = {p.name() for p in processes}
        assert {"gcs_server", "raylet"} <= names, names
        sockets = listening(processes)
        assert len(sockets) >= 6, sockets  # driver, keeper, GCS, raylet (2), agent, workers
        exposed = [s for s in sockets if not loopback(s[0])]
        assert not exposed, exposed
        with socket.create_server(("0.0.0.0", 0)) as control:  # the probe can see an exposed port
            hosts = other_addresses()
            assert all(answers(h, control.getsockname()[1]) for h in hosts)
            reachable = [(h, port) for h in hosts for _, port, _ in sockets if answers(h, port)]
        assert not reachable, reachable

        directory = keeper_directory(processes)
        assert directory.exists()
        sweep.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        while (alive(processes) or directory.exists()) and time.monotonic() < killed + 15:
            time.sleep(0.1)
        gone_after = time.monotonic() - killed
        assert not alive(processes), alive(processes)
        assert not [port for _, port, _ in sockets if answers("127.0.0.1", port)]
        assert not directory.exists()
        assert gone_after < 8, f"{gone_after:.1f} s"
    finally:
        sweep.kill()


@pytest.mark.parametrize(
    ("address", "message"),
    [
        ("127.0.0.1:1", "--address 127.0.0.1:1: nothing answers there (Connection refused)"),
        ("no-such-host.invalid:6379", "--address no-such-host.invalid:6379: the host"),
        ("10.0.0.1", "--address '10.0.0.1' is not HOST:PORT"),
        ("host:99999", "--address 'host:99999' is not HOST:PORT"),
        ("ray://10.0.0.1:10001", "Ray Client (ray://) addresses are not supported"),
        ("", "--address '' is not HOST:PORT"),
    ],
)
def test_a_bad_address_is_refused_at_once(address, message):
    began = time.monotonic()
    with pytest.raises(ValueError, match="expected HOST:PORT") as refused:
        check_address(address)
    assert time.monotonic() - began < 5
    assert message in str(refused.value) and "\n" not in str(refused.value)


def test_a_listener_that_is_not_a_ray_gcs_is_one_line_from_the_command(tmp_path):
    with socket.create_server(("127.0.0.1", 0)) as mute:  # accepts, never answers
        address = f"127.0.0.1:{mute.getsockname()[1]}"
        began = time.monotonic()
        command = [sys.executable, "-m", "lab", "sweep", *ARGS, "--iterations", "5"]
        command += ["--out", str(tmp_path / "out"), "--address", address]
        done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, timeout=60)
        took = time.monotonic() - began
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert f"--address {address}: what answers there is not a Ray GCS (no answer)" in done.stderr
    assert "expected HOST:PORT" in done.stderr
    assert took < 20, f"{took:.1f} s"  # the command's start-up (torch) included


def test_the_check_of_a_silent_listener_leaves_nothing_to_say_later(tmp_path):
    """Ray's client goes on asking a listener that never answers, and writes so to stderr 5 s
    after it began: a process that takes its time to exit after the refusal (a loaded machine)
    must not print it after the one line."""
    with socket.create_server(("127.0.0.1", 0)) as mute:
        address = f"127.0.0.1:{mute.getsockname()[1]}"
        code = (
            "import sys, time\n"
            "from lab.loop.ray_executor import check_address\n"
            "try:\n"
            f"    check_address({address!r})\n"
            "except ValueError as error:\n"
            "    print(error, file=sys.stderr)\n"
            "time.sleep(4)  # past the 5 s since the question began\n"
        )
        done = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60
        )
    assert done.returncode == 0 and done.stderr.count("\n") == 1, done.stderr
    assert "what answers there is not a Ray GCS (no answer)" in done.stderr


def test_a_good_address_joins_the_cluster_there_and_its_end_leaves_nothing():
    def worker() -> int:
        return os.getpid()

    with local_instance() as gcs:
        with connected(gcs):  # as `lab sweep --address GCS` joins it
            assert ray.get(ray.remote(worker).remote()) != os.getpid()
            keeper = [
                p for p in psutil.Process().children() if "keep_local_instance" in str(p.cmdline())
            ]
            processes = [*keeper, *keeper[0].children(recursive=True)]
            assert "raylet" in {p.name() for p in processes}
    assert not alive(processes), alive(processes)
