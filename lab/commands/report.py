"""`lab report`: the results table and the paper's figures from run recordings (.rrd), offline.

    lab report [FILE_OR_DIR ...] [--out DIR]

Each recording is read with rerun's chunk reader (no viewer, no network): its /config and the
bandit's series only, never images. Runs are grouped into settings (preset, bandit, params);
their seeds are the replicates. DIR receives the figures (`lab.report.figures`) and report.md:
the results table (`lab.report.table`, as `lab sweep` writes it) and the figures. A killed run's
file (no footer) is reported up to its last recorded iteration and marked "stopped at k/N"; one
cut mid-message is read up to the cut. A file that cannot be read, or is not a run's recording,
prints one line to stderr ("skipped PATH: why") and the others are reported; if none can be
read, the one line says why the first could not.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

from lab.commands.outputs import check_new, writing


@dataclass(frozen=True)
class ReportSettings:
    """Settings of `lab report`."""

    paths: tuple[str, ...] = field(default=("recordings",), metadata={"positional": True})
    """recordings to report: .rrd files, or directories (every *.rrd below them, hidden folders
    skipped)"""
    out: str = "report"
    """directory the figures and report.md are written to"""
    force: bool = False
    """overwrite a report already in --out"""

    def __post_init__(self) -> None:
        if not all(self.paths):
            raise ValueError("a recording's path is empty: give .rrd files or directories")


def find_recordings(paths: tuple[str, ...]) -> list[Path]:
    """The files named, and every *.rrd below the directories named, in order (none in a hidden
    folder: a compaction a kill cut short leaves its scratch folder, `.compact-*`)."""
    files: list[Path] = []
    for name in paths:
        path = Path(name)
        if path.is_dir():
            found = (p for p in path.rglob("*.rrd") if p.is_file())
            files += sorted(p for p in found if not _hidden(p.relative_to(path).parent))
        elif path.is_file():
            files.append(path)
        else:
            raise FileNotFoundError(f"no such recording file or directory: {name}")
    if not files:
        raise ValueError(f"no .rrd files in {', '.join(paths)}")
    return files


def _hidden(folder: Path) -> bool:
    return any(part.startswith(".") for part in folder.parts)


def main(settings: ReportSettings) -> None:
    """Figures and a table from run recordings (.rrd), offline."""
    # Imported here, not above: `lab report --help` needs neither matplotlib nor rerun.
    from lab.loop.results import RunResult
    from lab.record.reader import read_run
    from lab.report.figures import FIGURES, SettingRecordings, write_figures
    from lab.report.table import (
        WEIGHTS_NOTE,
        SettingResults,
        best_settings,
        by_setting,
        markdown_table,
    )

    out = Path(settings.out)
    with writing(out):  # one report at a time into a directory
        for name in ("report.md", *FIGURES):
            check_new(out / name, settings.force, other="directory")
        files = find_recordings(settings.paths)
        recorded, skipped = [], []
        for path in files:
            try:
                run = read_run(path)
                recorded.append((RunResult.of_recording(run), run))
            except ValueError as error:
                skipped.append(str(error))
        if not recorded:
            more = f" (and {len(skipped) - 1} more)" if len(skipped) > 1 else ""
            raise ValueError(
                f"none of the {len(files)} recordings in {', '.join(settings.paths)} could be "
                f"read: {skipped[0]}{more}"
            )
        for reason in skipped:
            print(f"skipped {reason}", file=sys.stderr)
        groups = by_setting(recorded, lambda pair: pair[0], paper=True)
        table, recordings = [], []
        for _, pairs in groups:
            results, runs = zip(*pairs, strict=True)
            first = results[0]
            table.append(
                SettingResults(first.preset, first.bandit, first.params, first.replicates, results)
            )
            recordings.append(
                SettingRecordings(first.preset, first.bandit, first.params, first.replicates, runs)
            )
        out.mkdir(parents=True, exist_ok=True)
        best = [s.key for s in best_settings(table)]
        figures = write_figures(recordings, best, out)
        lines = [
            "# Bandit runs",
            "",
            f"{len(recorded)} runs in {len(table)} settings. Values are mean ± std across seeds "
            f"(ddof 0) of each run's last recorded iteration. {WEIGHTS_NOTE}",
            "",
            *markdown_table(table),
        ]
        for name, title in figures.items():
            lines += ["", f"## {title}", "", f"![{title}]({name})"]
        if skipped:
            lines += ["", "## Files not read", ""] + [f"- {reason}" for reason in skipped]
        (out / "report.md").write_text("\n".join(lines) + "\n")
        print(f"report of {len(recorded)} runs in {len(table)} settings: {out / 'report.md'}")
