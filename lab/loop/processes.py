"""The local executor on every core: each group of a sweep (`lab.loop.sweep.Group`) in a worker
process of its own, started afresh (`spawn`: no torch state is forked), results sent back.

The driver (this process) starts the workers, then opens the truth once, so that a truth not
yet in the cache is computed once, not once per worker; the workers import torch meanwhile and
open the truth from the cache when told to go. They tell their progress, their results or their
failure through one queue. Each runs torch and BLAS on the sweep's `--threads` threads.

Nothing of a sweep outlives its driver: each worker asks Linux to SIGKILL it when the driver
dies (PR_SET_PDEATHSIG: a driver killed by SIGKILL too), and a driver that stops (Ctrl-C, a
worker's failure) stops every worker before it returns. A worker stopped by Ctrl-C closes its
recordings as a one-process sweep does; the same command resumes from the checkpoints.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import queue
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterator
from multiprocessing.synchronize import Event
from typing import Any

import skills
from lab.loop.results import RunResult
from lab.loop.sweep import Group, run_group

PR_SET_PDEATHSIG = 1
BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
TELL_EVERY_S = 0.25
"""How often a worker tells its progress (and at its last iteration)."""
POLL_S = 0.25
"""How often the driver looks for a worker that died without a word."""
STOP_S = 10.0
"""How long a stopped worker may take to close its recordings before it is killed."""


def execute_in_processes(
    jobs: list[Group], advanced: Callable[[str, int], None], say: Callable[[str], None]
) -> list[RunResult]:
    """Every group run to the end in a worker process; every run's results, in the groups'
    order. `advanced(group, t)` hears each group's progress, `say` the truth's start-up."""
    context = multiprocessing.get_context("spawn")
    news = context.Queue()
    go = context.Event()
    workers = [
        context.Process(
            target=work, args=(job, news, go, os.getpid()), name=f"lab sweep {job.name}"
        )
        for job in jobs
    ]
    with blas_threads(jobs[0].settings.threads):
        for worker in workers:
            worker.start()
    finished: dict[str, list[RunResult]] = {}
    try:
        settings = jobs[0].settings
        with skills.use_threads(settings.threads):
            settings.open_truth(settings.open_source(), say)  # computed once, then cached
        go.set()
        while len(finished) < len(jobs):
            try:
                kind, name, payload = news.get(timeout=POLL_S)
            except queue.Empty:
                check_alive(workers, jobs, finished)
                continue
            if kind == "advanced":
                advanced(name, payload)
            elif kind == "done":
                finished[name] = payload
            else:
                raise (ValueError if kind == "refused" else RuntimeError)(payload)
    finally:
        stop(workers, at_once=len(finished) < len(jobs))
    return [result for job in jobs for result in finished[job.name]]


@contextlib.contextmanager
def blas_threads(threads: int) -> Iterator[None]:
    """Processes started in the block run BLAS (numpy's linear algebra: LinUCB, LinTS) on
    `threads` threads, as torch, unless the environment says otherwise: a BLAS of one thread per
    core in each worker would oversubscribe the cores, and OpenBLAS's threads spin when they do.
    """
    told = {name: str(threads) for name in BLAS_THREADS if name not in os.environ}
    os.environ.update(told)
    try:
        yield
    finally:
        for name in told:
            del os.environ[name]


def check_alive(
    workers: list[multiprocessing.Process], jobs: list[Group], finished: dict[str, Any]
) -> None:
    """RuntimeError if a worker ended without its results (killed: by the system, say)."""
    for worker, job in zip(workers, jobs, strict=True):
        if worker.exitcode is not None and job.name not in finished:
            raise RuntimeError(
                f"the worker process of group {job.name} ended with exit code {worker.exitcode} "
                "before its results; the same command resumes from the last checkpoint"
            )


def stop(workers: list[multiprocessing.Process], at_once: bool) -> None:
    """Every worker ended. Those still running after `STOP_S` (at once: a sweep stopped or
    failed) are interrupted as Ctrl-C would (they close their recordings), then killed if they
    take `STOP_S` longer."""
    if not at_once:
        join(workers, STOP_S)  # their results are in: they are on their way out
    for worker in workers:
        if worker.is_alive():
            os.kill(worker.pid, signal.SIGINT)
    join(workers, STOP_S)
    for worker in workers:
        if worker.is_alive():
            worker.kill()
            worker.join()


def join(workers: list[multiprocessing.Process], seconds: float) -> None:
    """Wait up to `seconds` in all for the workers to end."""
    deadline = time.monotonic() + seconds
    for worker in workers:
        worker.join(max(deadline - time.monotonic(), 0.0))


def work(group: Group, news: multiprocessing.Queue, go: Event, driver: int) -> None:
    """A worker: wait for the driver's truth, run the group, send its results (or why not)."""
    die_with(driver)
    signal.signal(signal.SIGINT, interrupt_once)
    try:
        go.wait()
        told = [0.0]

        def tell(name: str, t: int) -> None:
            if time.monotonic() - told[0] > TELL_EVERY_S or t == group.settings.iterations:
                news.put(("advanced", name, t))
                told[0] = time.monotonic()

        results = run_group(group, tell)  # the driver has said how the truth was opened
        news.put(("done", group.name, results))
    except KeyboardInterrupt:  # the driver stops: the recordings are closed, nothing to say
        pass
    except ValueError as error:
        news.put(("refused", group.name, str(error)))
    except Exception:  # whatever it was reaches the driver, which raises it
        news.put(("failed", group.name, f"group {group.name} failed:\n{traceback.format_exc()}"))
    finally:
        news.close()
        news.join_thread()


def interrupt_once(signum: int, frame: Any) -> None:
    """Ctrl-C: stop the group (it closes its recordings); a second one cannot cut that short."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


def die_with(driver: int) -> None:
    """Have Linux SIGKILL this process when the driver dies (no-op elsewhere); exit now if it
    is already gone."""
    if sys.platform == "linux":
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != driver:
        os._exit(1)
