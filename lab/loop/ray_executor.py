"""The Ray executor of a sweep: each group of runs (`lab.loop.sweep.Group`) as a Ray task, on
a local Ray instance or a cluster that shares the output directory."""

from __future__ import annotations

import time
from collections.abc import Callable

from lab.loop.results import RunResult
from lab.loop.sweep import Group, run_group


def ray_execute(
    jobs: list[Group], address: str, advanced: Callable[[str, int], None]
) -> list[RunResult]:
    """Each group as a Ray task (on a local Ray instance, or the cluster at `address`); the
    tasks tell their progress through a Ray queue, at most a few times a second each."""
    import ray
    from ray.util.queue import Queue

    ray.init(address=address or None, include_dashboard=False, log_to_driver=False)
    try:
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
    finally:
        ray.shutdown()
