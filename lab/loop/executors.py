"""Running a sweep's groups to the end: in this process (local, one group), in worker processes
(local, several groups: `lab.loop.processes`), or as Ray tasks (`lab.loop.ray_executor`,
loaded only when asked for), under one progress bar."""

from __future__ import annotations

from tqdm import tqdm

from lab.loop.results import RunResult
from lab.loop.sweep import Group, run_group


def execute(
    jobs: list[Group], executor: str, address: str = "", progress: bool = True
) -> list[RunResult]:
    """Every group run to the end by the executor, with one progress bar over every run's
    episodes; every run's results, in the groups' order."""
    total = sum(job.settings.iterations * len(job.specs) for job in jobs)
    runs = {job.name: len(job.specs) for job in jobs}
    done: dict[str, int] = {}
    desc = f"{sum(runs.values())} runs"
    with tqdm(total=total, disable=not progress, unit=" episodes", desc=desc) as bar:

        def advanced(name: str, t: int) -> None:
            bar.update((t - done.get(name, 0)) * runs[name])
            done[name] = t

        if executor == "local" and len(jobs) == 1:
            return run_group(jobs[0], advanced, bar.write)
        if executor == "local":
            from lab.loop.processes import execute_in_processes

            return execute_in_processes(jobs, advanced, bar.write)
        from lab.loop.ray_executor import ray_execute  # Ray is an extra: loaded only here

        return ray_execute(jobs, address, advanced)
