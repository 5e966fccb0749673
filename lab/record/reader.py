"""Reading a run's recording back, offline: no viewer, no network (rerun's chunk reader).

`read_chunks` reads any recording, with or without a footer, even one cut mid-message by a kill;
`read_run` reads one run's /config and its bandit series (never images) into a `RecordedRun`.
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
import warnings
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from rerun.chunk import Chunk, RrdReader

from lab.record.viewer import rerun_binary

ENTITIES = [
    "/config",
    "/bandit/reward",
    "/bandit/mean_reward",
    "/bandit/regret",
    "/bandit/estimate/**",
    "/bandit/mean_weight/**",
    "/bandit/arms",
]
"""What `read_run` reads of a recording."""
CONFIG_KEYS = ("name", "bandit", "params", "seed", "preset", "skills", "iterations")
"""The /config keys a run's recording must have."""


def read_chunks(path: str | Path, content: list[str] | None = None) -> list[Chunk]:
    """The chunks of a recording (of the entities `content` names), with or without a footer.

    A file cut mid-message (a run killed while writing) is refused whole by the reader; what
    precedes the cut is then read from a copy that `rerun rrd optimize --continue-on-error`
    writes. Raises the reader's error when even that fails.
    """
    path = Path(path)
    try:
        return _read_chunks(path, content)
    except (RuntimeError, ValueError) as error:
        if "exceeds file size" not in str(error):
            raise
        with tempfile.TemporaryDirectory() as scratch:
            try:
                return _read_chunks(_recovered_prefix(path, Path(scratch)), content)
            except (RuntimeError, ValueError, subprocess.CalledProcessError):
                raise error from None


def _read_chunks(path: Path, content: list[str] | None) -> list[Chunk]:
    with warnings.catch_warnings():
        # A killed run's file has no footer; the stream reads it all the same.
        warnings.filterwarnings("ignore", message="RRD file has no footer")
        stream = RrdReader(path).stream()
        if content is not None:
            stream = stream.filter(content=content)
        return list(stream.collect().stream())


def _recovered_prefix(path: Path, scratch: Path) -> Path:
    fixed = scratch / "recovered.rrd"
    env = {**os.environ, "XDG_CONFIG_HOME": str(scratch), "XDG_DATA_HOME": str(scratch)}
    command = [str(rerun_binary()), "rrd", "optimize", "--continue-on-error", str(path)]
    subprocess.run(
        [*command, "-o", str(fixed)], check=True, capture_output=True, env=env, timeout=120
    )
    return fixed


def recording_id(path: Path) -> str | None:
    """The recording id of the file's first recording (None if it cannot be read)."""
    try:
        found = RrdReader(str(path)).recordings()
    except (OSError, ValueError, RuntimeError):
        return None
    return found[0].recording_id if found else None


def rows_before(path: Path, iteration: int) -> list[Chunk]:
    """The temporal rows a recording logged before `iteration` (what a resumed run keeps)."""
    kept = []
    for chunk in read_chunks(path):
        if chunk.is_static or "iteration" not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        before = batch.filter(pc.less(batch.column("iteration"), iteration))
        if before.num_rows:
            kept += Chunk.from_record_batch(before)
    return kept


@dataclass(frozen=True)
class RecordedRun:
    """One run read back from its recording: the configuration and the per-iteration series."""

    path: Path
    """the .rrd file"""
    config: dict[str, Any]
    """the run's configuration (the JSON of /config)"""
    iteration: np.ndarray
    """the iterations recorded, ascending (int64); every series below is indexed like it"""
    reward: np.ndarray
    """R_t, the episode's return"""
    mean_reward: np.ndarray
    """the running mean of R_1..R_t"""
    regret: np.ndarray
    """cumulative regret against the oracle's best"""
    estimate: np.ndarray
    """the bandit's best-weight estimate of the first skill, w (NaN where not recorded)"""
    mean_weight: np.ndarray
    """the mean of the first skill's weights chosen so far (NaN where not recorded)"""
    arm_counts: np.ndarray | None
    """the last recorded arm-selection counts (finite and contextual bandits), else None"""

    @property
    def done(self) -> int:
        """Iterations recorded."""
        return len(self.iteration)

    @property
    def planned(self) -> int:
        """Iterations the run was configured for."""
        return int(self.config["iterations"])


def read_run(path: str | Path) -> RecordedRun:
    """Read one run's recording: its /config and bandit series (ValueError if it cannot)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such recording file: {path}")
    try:
        chunks = read_chunks(path, ENTITIES)
    except (RuntimeError, ValueError) as error:
        raise ValueError(f"{path}: {unreadable_reason(path, error)}") from None
    batches: dict[str, list[pa.RecordBatch]] = defaultdict(list)
    for chunk in chunks:
        batch = chunk.to_record_batch()
        if chunk.entity_path == "/config" or "iteration" in batch.schema.names:
            batches[chunk.entity_path].append(batch)
    config = read_config(path, batches["/config"])
    required = [scalars(batches[f"/bandit/{name}"]) for name in ("reward", "mean_reward", "regret")]
    iteration = required[0][0]
    for iterations, _ in required[1:]:
        iteration = np.intersect1d(iteration, iterations)
    if len(iteration) == 0:
        raise ValueError(f"{path}: no iterations recorded (stopped at 0/{config['iterations']})")
    reward, mean_reward, regret = (on(iteration, *series) for series in required)
    first = config["skills"][0]
    estimate = on(iteration, *scalars(batches[f"/bandit/estimate/{first}"]))
    mean_weight = on(iteration, *scalars(batches[f"/bandit/mean_weight/{first}"]))
    return RecordedRun(
        path, config, iteration, reward, mean_reward, regret, estimate, mean_weight, arms(batches)
    )


def unreadable_reason(path: Path, error: Exception) -> str:
    """Why the rerun reader refused a file, in a few words."""
    reason = str(error).removeprefix(f"Failed to read RRD file at {path}: ")
    if "exceeds file size" in reason:
        return (
            f"truncated mid-message ({reason}); `rerun rrd optimize --continue-on-error {path}"
            " -o FIXED.rrd` recovers what precedes the cut"
        )
    return reason


def read_config(path: Path, batches: list[pa.RecordBatch]) -> dict[str, Any]:
    """The run's configuration from its /config TextDocument."""
    if not batches or "TextDocument:text" not in batches[-1].schema.names:
        raise ValueError(f"{path}: no /config (not a lab run's recording)")
    text = batches[-1].column("TextDocument:text")[-1].as_py()[0]
    try:
        config = json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: /config is not JSON ({error})") from None
    missing = [key for key in CONFIG_KEYS if key not in config]
    if missing:
        raise ValueError(f"{path}: /config lacks {', '.join(missing)} (not a lab run's recording)")
    return config


def scalars(batches: list[pa.RecordBatch]) -> tuple[np.ndarray, np.ndarray]:
    """A Scalars series' iterations (ascending, the last value logged at each) and values."""
    if not batches:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    iterations = np.concatenate([b.column("iteration").to_numpy() for b in batches])
    values = np.concatenate([b.column("Scalars:scalars").flatten().to_numpy() for b in batches])
    order = np.argsort(iterations, kind="stable")
    iterations, values = iterations[order], values[order]
    last = np.append(iterations[1:] != iterations[:-1], True)
    return iterations[last], values[last]


def on(grid: np.ndarray, iterations: np.ndarray, values: np.ndarray) -> np.ndarray:
    """A series' values at the iterations of `grid` (NaN where it has none)."""
    out = np.full(len(grid), np.nan)
    _, at, where = np.intersect1d(grid, iterations, assume_unique=True, return_indices=True)
    out[at] = values[where]
    return out


def arms(batches: dict[str, list[pa.RecordBatch]]) -> np.ndarray | None:
    """The arm-selection counts of the last iteration that logged them."""
    if not batches["/bandit/arms"]:
        return None
    last = max(batches["/bandit/arms"], key=lambda b: b.column("iteration").to_numpy().max())
    row = int(np.argmax(last.column("iteration").to_numpy()))
    return np.asarray(last.column("BarChart:values")[row].as_py()[0]["buffer"], dtype=float)
