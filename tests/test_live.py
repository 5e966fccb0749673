"""Live streaming (`lab.record.live`): a real `lab run` streams to a real Rerun gRPC server
while it writes its file, and what arrives is what the file holds; a viewer that goes away
leaves the run and its file whole; --serve serves on loopback until Ctrl-C or SIGTERM; flags
that cannot work are refused in one line before anything starts."""

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader
from servers import free_ports, receiver

from lab.record.reader import read_chunks, read_run, recording_id

ROOT = Path(__file__).resolve().parents[1]
RUN = ["run", "--skills", "oracle", "--truth-layouts", "20", "--max-steps", "50", "--no-progress"]


@pytest.fixture
def lab(rerun_env):
    """Start `lab ARGS` (output piped, as text); every child is killed at the test's end, so a
    run that hangs fails its test instead of outliving it."""
    children: list[subprocess.Popen] = []

    def start(args: list[str], stderr: int = subprocess.PIPE) -> subprocess.Popen:
        command = [sys.executable, "-m", "lab", *args]
        child = subprocess.Popen(command, cwd=ROOT, env=rerun_env, text=True,
                                 stdout=subprocess.PIPE, stderr=stderr)  # fmt: skip
        children.append(child)
        return child

    yield start
    for child in children:
        child.kill()
        child.communicate()


def entities(path: Path) -> set[str]:
    return {chunk.entity_path for chunk in read_chunks(path)}


def test_a_run_streams_to_a_grpc_server_what_it_writes_to_its_file(rerun_env, lab, tmp_path):
    (port,), received, written = free_ports(1), tmp_path / "received.rrd", tmp_path / "run.rrd"
    server = receiver(rerun_env, port, received)
    try:
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        args = [*RUN, "--iterations", "40", "--out", str(written), "--connect", url]
        err = lab(args).communicate(timeout=300)[1]
        assert "error" not in err, err
    finally:
        server.send_signal(signal.SIGINT)
        server.wait(timeout=30)
    streamed, saved = read_run(received), read_run(written)
    assert saved.done == streamed.done == 40
    assert streamed.config == saved.config
    for field in ("iteration", "reward", "mean_reward", "regret", "estimate", "mean_weight"):
        np.testing.assert_array_equal(getattr(streamed, field), getattr(saved, field))
    assert entities(received) == entities(written)
    assert {"/env/frame", "/q/composed", "/bandit/hoo/tree"} <= entities(written)


@pytest.mark.slow
def test_a_viewer_that_goes_away_leaves_the_run_and_its_file_whole(rerun_env, lab, tmp_path):
    (port,), written = free_ports(1), tmp_path / "run.rrd"
    server = receiver(rerun_env, port, tmp_path / "received.rrd")
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    args = [*RUN, "--iterations", "400", "--out", str(written), "--connect", url]
    run = lab(args)
    assert run.stdout.readline().startswith("the oracle's truth")
    server.send_signal(signal.SIGKILL)  # gone while the run streams
    server.wait(timeout=30)
    out, err = run.communicate(timeout=300)
    assert run.returncode == 0, err
    assert "400 iterations" in out
    assert read_run(written).done == 400
    assert err.count(f"warning: the viewer at {url} went away") <= 1


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_serve_shows_the_run_on_loopback_until_stopped(lab, tmp_path, stop):
    page, grpc = free_ports(2)
    written = tmp_path / "run.rrd"
    args = [*RUN, "--iterations", "5", "--out", str(written), "--serve",
            "--serve-port", str(page), "--grpc-port", str(grpc)]  # fmt: skip
    run = lab(args, stderr=subprocess.DEVNULL)
    try:
        shown = re.fullmatch(r"Rerun web viewer \(pid (\d+)\): (\S+)\n", run.stdout.readline())
        assert shown, "no URL printed"
        pid, url = int(shown[1]), shown[2]
        assert url.startswith(f"http://127.0.0.1:{page}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A")
        lines = iter(run.stdout.readline, "")
        assert any(
            line.startswith("finished; the web viewer goes on serving at http://127.0.0.1:")
            for line in lines
        )
        import urllib.request

        loopback_only = urllib.request.build_opener(urllib.request.ProxyHandler({}))
        with loopback_only.open(url, timeout=10) as response:
            assert response.status == 200
        run.send_signal(stop)
        run.communicate(timeout=30)
    finally:
        run.kill()  # only if it did not stop
    assert run.returncode in (0, 130, -signal.SIGINT)
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)  # the server went with it
    assert read_run(written).done == 5


@pytest.mark.parametrize(
    ("flags", "said"),
    [
        (["--connect", "--spawn"], "choose one of --connect, --spawn and --serve, got --connect"),
        (["--connect", "nowhere"], "--connect must be a Rerun URL such as rerun+http://"),
        (["--connect", "rerun+http://127.0.0.1:1/proxy"], "nothing listens at 127.0.0.1:1"),
        (["--spawn"], "--spawn opens the native Rerun viewer, which needs a display"),
        (["--serve", "--serve-port", "9000", "--grpc-port", "9000"], "must differ, both are 9000"),
        (["--serve", "--grpc-port", "70000"], "--grpc-port must be a whole number in 1..65535"),
    ],
)
def test_live_flags_that_cannot_work_are_refused_in_one_line(lab, tmp_path, flags, said):
    written = tmp_path / "run.rrd"
    run = lab([*RUN, "--iterations", "2", "--out", str(written), *flags])
    err = run.communicate(timeout=120)[1]
    assert run.returncode == 2 and said in err and len(err.splitlines()) == 1, err
    assert not written.exists()


def test_a_bandit_run_started_in_the_gui_streams_what_it_records(rerun_env, tmp_path):
    """`lab gui --record FILE --connect URL`: a run started from the page (its session, no
    browser needed) streams to a real gRPC server what it writes to FILE."""
    import time

    from lab.gui.session import Session

    (port,), received, written = free_ports(1), tmp_path / "received.rrd", tmp_path / "gui.rrd"
    server = receiver(rerun_env, port, received)
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    session = Session("oracle", truth_layouts=20, max_steps=50, record=written, stream_to=url)
    session.wait_for_skills()
    try:
        session.apply({"start_run": {"bandit": "hoo", "params": "", "seed": 0, "iterations": 30}})
        assert session.messages["bandit"] == "", session.messages
        deadline = time.monotonic() + 120
        while session.run.going and time.monotonic() < deadline:
            time.sleep(0.1)
    finally:
        session.close()
        server.send_signal(signal.SIGINT)
        server.wait(timeout=30)
    streamed, saved = read_run(received), read_run(written)
    assert saved.done == streamed.done == 30
    np.testing.assert_array_equal(streamed.reward, saved.reward)
    assert entities(received) == entities(written)


def test_lab_gui_streams_only_what_it_records(lab):
    run = lab(["gui", "--skills", "oracle", "--serve"])
    err = run.communicate(timeout=120)[1]
    assert run.returncode == 2
    assert (
        err == "error: --serve streams the runs that --record writes: give --record FILE.rrd too\n"
    )


def test_a_sweep_streams_every_run_to_one_viewer(rerun_env, lab, tmp_path):
    """`lab sweep --connect`: each run's recording arrives at the one gRPC server, as written."""
    (port,), received, out = free_ports(1), tmp_path / "received.rrd", tmp_path / "sweep"
    server = receiver(rerun_env, port, received)
    try:
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        args = ["sweep", "--algorithms", "hoo", "ucb", "--settings", "1", "--seeds", "0",
                "--iterations", "8", "--checkpoint-every", "4", "--skills", "oracle",
                "--truth-layouts", "20", "--max-steps", "50", "--out", str(out),
                "--connect", url, "--no-progress"]  # fmt: skip
        err = lab(args).communicate(timeout=300)[1]
        assert "error" not in err, err
    finally:
        server.send_signal(signal.SIGINT)
        server.wait(timeout=30)
    files = sorted((out / "runs").glob("*.rrd"))
    assert len(files) == 2
    stores = {store.recording_id: store for store in RrdReader(received).recordings()}
    assert sorted(stores) == sorted(recording_id(path) for path in files)
    for path in files:  # each run's recording arrived whole, as a recording of its own
        store = stores[recording_id(path)]
        streamed = {chunk.entity_path for chunk in RrdReader(received).stream(store=store)}
        assert entities(path) == streamed, path.name
