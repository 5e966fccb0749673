"""`lab study`: the exact map of when weighted composition pays off (`lab.loop.study`).

    lab study [--taus T ...] [--dvs DV ...] [--layouts N] [--weight-step S] [--shift-step S]
              [--no-dqn] [--workers K] [--out DIR] [--force]

Over tau x dv x policy x rule (and the oracle's skills or the shipped DQN skills), the best
mean return, w* with its tie interval, the gaps to w = 0.5 and to the better edge (w = 0 or 1),
and the skills' wrong pickups; DIR receives map.png, dqn.png, map.md, map.csv (`lab.report.study`)
and map.rrd (`lab.record.study`). No bandit and no sampled episode: every number is the oracle's
exact expectation over the truth's layouts.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from lab.commands.outputs import check_new, writing
from lab.commands.settings import MAX_LAYOUTS, check_ranges, command_line, usable_cores

TAUS = (0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.15, 0.2, 0.3, 0.5, 0.7, 1.0)
"""`lab.loop.study.TAUS`, written here so that `lab study --help` need not load the lab."""
DVS = (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.75, 1.0, 1.5, 2.0)
"""`lab.loop.study.DVS` (a test checks they agree)."""


@dataclass(frozen=True)
class StudySettings:
    """Settings of `lab study`."""

    taus: tuple[float, ...] = TAUS
    """temperatures of the skills and of Eq. 9 (and of the Boltzmann policy)"""
    dvs: tuple[float, ...] = DVS
    """value asymmetries: v(purple circle) = 1, v(beige square) = 1 - dv, in 0..2"""
    layouts: int = field(default=1000, metadata={"range": (2, MAX_LAYOUTS)})
    """the truth's random layouts each number is an exact mean over"""
    weight_step: float = 0.05
    """step of the linear weight grid w = 0, step, ..., 1 (it must divide 1)"""
    shift_step: float = 0.1
    """step of the shifts tau log(w / (1 - w)) in -1..1 whose weights Eq. 9's grid adds"""
    dqn: bool = True
    """also the shipped DQN skills, at the taus the library holds"""
    workers: int = field(default=usable_cores(), metadata={"range": (1, 256)})
    """processes the (skills, tau) pairs are spread over (the map is the same for any number)"""
    out: str = "recordings/study"
    """directory the figures, tables and recording are written to"""
    force: bool = False
    """overwrite a study already in --out"""

    def __post_init__(self) -> None:
        check_ranges(self)


FILES = ("map.png", "dqn.png", "map.md", "map.csv", "map.rrd")


def main(settings: StudySettings) -> None:
    """Compute the map, then write its figures, tables and recording."""
    from tqdm import tqdm

    from lab.loop.study import StudyGrid, study_map
    from lab.record.study import record_map
    from lab.report.study import region_summary, tensors, write_study

    grid = StudyGrid(
        taus=settings.taus,
        dvs=settings.dvs,
        layouts=settings.layouts,
        weight_step=settings.weight_step,
        shift_step=settings.shift_step,
        dqn=settings.dqn,
    )
    out = Path(settings.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file; give a directory")
    with writing(out):
        for name in FILES:
            check_new(out / name, settings.force, other="directory")
        pairs = grid.pairs()
        start = time.monotonic()
        print(
            f"lab study: {len(pairs)} (skills, tau) pairs x {len(grid.dvs)} dv x "
            f"{len(grid.policies)} policies x {len(grid.rules)} rules on {grid.layouts} layouts, "
            f"{settings.workers} worker(s)",
            file=sys.stderr,
        )
        bar = tqdm(total=len(pairs), unit="pair", file=sys.stderr)

        def done(kind: str, tau: float) -> None:
            bar.set_postfix_str(f"{kind} tau {tau:g}", refresh=False)
            bar.update()

        cells = study_map(grid, workers=min(settings.workers, len(pairs)), done=done)
        bar.close()
        seconds = time.monotonic() - start
        command = command_line("study", settings, leave_out=("force", "workers"))
        write_study(cells, out, command, seconds)
        maps, axes = tensors(cells)
        lines = ["# lab study", "", f"`{command}`", "", *(f"- {a}" for a in axes), ""]
        table = "\n".join([*lines, *region_summary(cells)])
        figures = {"map": out / "map.png", "dqn": out / "dqn.png"}
        record_map(out / "map.rrd", maps, figures, table)
    print("\n".join(region_summary(cells)))
    print(f"lab study: the map in {seconds:.0f} s; wrote {', '.join(str(out / f) for f in FILES)}")
