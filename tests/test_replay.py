"""`lab replay`: the real Rerun binary serves a real recording to a web viewer on 127.0.0.1 only,
and stops when Ctrl-C reaches `replay`; bad paths and ports are refused before anything starts."""

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from servers import free_ports

from lab.commands.replay import ReplaySettings, main, recordings_of
from lab.record.compare import comparison
from lab.record.reader import read_chunks, read_run
from lab.record.viewer import has_display, rerun_binary, viewer_argv
from lab.record.writer import RunRecording

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    rr.set_strict_mode(True)
    path = tmp_path_factory.mktemp("replay") / "run.rrd"
    config = {
        "name": "replay-test",
        "bandit": "ucb",
        "params": {"c": 1.0},
        "seed": 0,
        "preset": "paper",
        "skills": ["purple_circle", "beige_square"],
        "iterations": 3,
    }
    run = RunRecording(path, config)
    for t in range(3):
        run.at(t)
        run.iteration(np.array([0.5, 0.5]), 1.0, 1.0, 0.0, np.array([0.5, 0.5]))
    run.close()
    return path


def listeners(port: int) -> set[str]:
    """The local addresses listening on TCP `port`, as the kernel writes them (hex)."""
    found = set()
    for table in (Path("/proc/net/tcp"), Path("/proc/net/tcp6")):
        if table.exists():
            for line in table.read_text().splitlines()[1:]:
                fields = line.split()
                address, hex_port = fields[1].split(":")
                if fields[3] == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
                    found.add(address)
    return found


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_without_a_display_the_web_viewer_serves_on_loopback_until_stopped(
    recording, rerun_env, tmp_path, stop
):
    port, grpc_port = free_ports(2)
    code = (
        "from lab.commands.replay import ReplaySettings, main, recordings_of; "
        f"main(ReplaySettings(({str(recording)!r},), port={port}, grpc_port={grpc_port}))"
    )
    log = tmp_path / "viewer.log"
    with log.open("w") as stderr:
        child = subprocess.Popen(
            [sys.executable, "-c", code],
            cwd=ROOT,
            env=rerun_env,
            stdout=subprocess.PIPE,
            stderr=stderr,
            text=True,
            start_new_session=True,
        )
    try:
        line = child.stdout.readline()
        shown = re.fullmatch(
            r"Rerun web viewer \(pid (\d+)\): (http://127\.0\.0\.1:(\d+)/\S+)\n", line
        )
        assert shown, (line, log.read_text())
        pid, url = int(shown[1]), shown[2]
        assert int(shown[3]) == port and f"127.0.0.1%3A{grpc_port}%2Fproxy" in url
        assert child.stdout.readline() == "Ctrl-C stops it.\n"
        loopback_only = urllib.request.build_opener(urllib.request.ProxyHandler({}))
        with loopback_only.open(url, timeout=10) as response:
            page = response.read()
        assert response.status == 200 and b"Rerun SDK-bundled web viewer" in page
        assert listeners(port) == {"0100007F"} and listeners(grpc_port) == {"0100007F"}

        child.send_signal(stop)
        out, _ = child.communicate(timeout=20)
        assert child.returncode == 0, log.read_text()
        assert out == "Rerun viewer stopped.\n"
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
        assert listeners(port) == set() and listeners(grpc_port) == set()
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)  # the session started above: replay and viewer
            child.wait()


def test_the_native_viewer_is_used_where_there_is_a_display(recording, monkeypatch):
    native = viewer_argv([recording], grpc_port=9292, web_port=None)
    assert native == [str(rerun_binary()), str(recording), "--bind", "127.0.0.1", "--port", "9292"]
    web = viewer_argv([recording], grpc_port=9292, web_port=9191)
    assert web == [*native, "--web-viewer", "--web-viewer-port", "9191"]
    with open(native[0], "rb") as binary:
        assert binary.read(2) != b"#!"  # the binary itself, not a script around it
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert not has_display()
    monkeypatch.setenv("WAYLAND_DISPLAY", "wayland-0")
    assert has_display()


def test_bad_paths_and_ports_are_refused_before_anything_starts(recording, tmp_path):
    with pytest.raises(ValueError, match="give the recording"):
        ReplaySettings()
    with pytest.raises(FileNotFoundError, match="no such recording file: .*missing.rrd"):
        main(ReplaySettings((str(recording), str(tmp_path / "missing.rrd"))))
    (tmp_path / "notes.txt").write_text("not a recording")
    with pytest.raises(ValueError, match=f"a recording is an .rrd file, got {tmp_path}/notes"):
        main(ReplaySettings((str(tmp_path / "notes.txt"),)))
    with pytest.raises(ValueError, match=f"no .rrd files in {tmp_path}"):
        main(ReplaySettings((str(tmp_path),)))
    with pytest.raises(ValueError, match="--port must be a port in 1..65535, got 0"):
        ReplaySettings((str(recording),), port=0)
    with pytest.raises(ValueError, match="--port and --grpc-port must differ, both are 9000"):
        ReplaySettings((str(recording),), port=9000, grpc_port=9000)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(ValueError, match=f"--port {port}: 127.0.0.1:{port} is taken"):
            settings = ReplaySettings(
                (str(recording),), port=port, grpc_port=free_ports(1)[0], web=True
            )
            main(settings)


def test_several_files_and_a_sweeps_directory_open_in_one_viewer(recording, tmp_path):
    sweep = tmp_path / "sweep" / "runs"
    sweep.mkdir(parents=True)
    for name in ("b.rrd", "a.rrd"):
        shutil.copy(recording, sweep / name)
    files = recordings_of((str(recording), str(tmp_path / "sweep")))
    assert files == [recording, sweep / "a.rrd", sweep / "b.rrd"]
    argv = viewer_argv(files, grpc_port=9292, web_port=None)
    assert argv[1:4] == [str(f) for f in files]


def test_several_runs_are_compared_side_by_side_under_their_names(recording, tmp_path):
    """Two copies of one run and another: one recording holding each below /runs/<name>
    (a repeated name told apart), with a view per run titled with its name."""
    other = tmp_path / "other.rrd"
    run = RunRecording(other, {**read_run(recording).config, "name": "other run"})
    run.at(0)
    run.iteration(np.array([0.2, 0.8]), -1.0, -1.0, 0.5, np.array([0.2, 0.8]))
    run.close()
    out = tmp_path / "comparison.rrd"
    names = comparison([recording, recording, other], out)
    assert names == ["replay-test", "replay-test-2", "other_run"]
    held = {chunk.entity_path for chunk in read_chunks(out)}
    for name in names:
        assert {f"/runs/{name}/bandit/regret", f"/runs/{name}/config"} <= held
    np.testing.assert_array_equal(scalar_column(out, "/runs/other_run/bandit/reward"), [-1.0])
    np.testing.assert_array_equal(
        scalar_column(out, "/runs/replay-test-2/bandit/reward"), read_run(recording).reward
    )


def scalar_column(path: Path, entity: str) -> np.ndarray:
    """The scalar values logged at `entity` (static styling left out)."""
    values = [
        value
        for chunk in read_chunks(path, [entity])
        if not chunk.is_static
        for row in chunk.to_record_batch().column("Scalars:scalars").to_pylist()
        for value in row
    ]
    return np.array(values)
