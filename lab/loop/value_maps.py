"""The skills' value maps on the truth's layouts (`ValueMaps`), and the disk store that keeps
them and the truth's tables between runs (`Cache`).

A layout's value maps are each skill's Q-values at every free cell the agent may stand on. A
learned skill's are computed only where asked for, a frame through each network per cell; the
order and the batches in which cells are computed are part of the numbers (a network's output
for a frame may differ in its last bits with the size of its batch), so cells are computed in
the order of (layout, cell), `CELLS_AT_ONCE` at a time, as they are asked for.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from lab.env.game import FREE_CELLS, N_ACTIONS, N_FREE, draw_layouts
from lab.loop.sources import SkillSource

CELLS_AT_ONCE = 256
"""Cells whose frames are drawn and passed through the skills at once."""


class ValueMaps:
    """The skills' Q-values at the cells of the truth's layouts [n_skills, layouts, 58, 5],
    computed where asked for (`at`, `compute`, `everywhere`) from sources whose Q is per cell
    (`SkillSource.per_cell`: a frame through each network), all at once from the others; what
    is computed is kept in the cache (`keep`) and read back."""

    def __init__(self, source: SkillSource, layouts: np.ndarray, cache: Cache | None) -> None:
        self.source, self.layouts, self._cache = source, layouts, cache
        values = cache.load("maps") if cache else None
        known = cache.load("known") if cache else None
        shape = (len(layouts), N_FREE)
        self.loaded = values is not None and known is not None and known.shape == shape
        if self.loaded:
            self.values, self.known = values, known
        else:  # a learned skill's values are filled in cell by cell; the others' all at once
            self.known = np.zeros(shape, dtype=bool)
            n_skills = len(source.names) if source.per_cell else 0
            self.values = np.zeros((n_skills, *shape, N_ACTIONS), np.float32)
        self._kept = int(self.known.sum()) if self.loaded else 0
        self._complete = bool(self.known.all())

    def at(self, rows: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """The Q-values [n_skills, k, 5] of layouts `rows` [k] with the agent on free cells
        `cells` [k] (indices into `FREE_CELLS`), computing those not known yet."""
        index = np.asarray(rows) * N_FREE + np.asarray(cells)
        self.compute(index)
        return self.gather(index)

    def compute(self, index: np.ndarray) -> None:
        """Compute the values of the (layout, cell) pairs `index` [k] (layout * 58 + cell) not
        known yet: all at once for a source that is not per cell; else each distinct pair
        once, in the order of (layout, cell), `CELLS_AT_ONCE` at a time."""
        if not self._complete:
            self._compute(index)

    def gather(self, index: np.ndarray) -> np.ndarray:
        """The known Q-values [n_skills, k, 5] of the pairs `index` [k] (layout * 58 + cell)."""
        flat = self.values.reshape(len(self.values), self.known.size, N_ACTIONS)
        return np.take(flat, index, axis=1)

    def _compute(self, index: np.ndarray) -> None:
        missing = ~self.known.reshape(-1)[index]
        if not missing.any():
            return
        if not self.source.per_cell:
            self.values = self.source.maps(self.layouts)
            self.known[:] = True
        else:
            asked = np.zeros(self.known.size, dtype=bool)
            asked[index[missing]] = True
            pairs = np.flatnonzero(asked)
            for start in range(0, len(pairs), CELLS_AT_ONCE):
                r, c = np.divmod(pairs[start : start + CELLS_AT_ONCE], N_FREE)
                states = self.layouts[r].copy()
                states[:, 0] = FREE_CELLS[c]
                self.values[:, r, c] = self.source.q(draw_layouts(states), states)
                self.known[r, c] = True
        self._complete = bool(self.known.all())

    def everywhere(self) -> np.ndarray:
        """Every cell's Q-values [n_skills, layouts, 58, 5]."""
        if not self._complete:
            self._compute(np.flatnonzero(~self.known))
            self.keep()
        return self.values

    def keep(self) -> None:
        """Save what is known to the cache, if it knows more than the cache holds."""
        known = int(self.known.sum())
        if self._cache and known > self._kept:
            self._cache.save("maps", self.values)
            self._cache.save("known", self.known)
            self._kept = known


class Cache:
    """Arrays kept on disk under a key (the skills, their hashes and the settings), each beside
    the SHA-256 of its bytes: written to temporaries and renamed, and read back only if whole and
    its bytes hash to what was kept (anything else is computed again, never trusted)."""

    def __init__(self, directory: Path, key: dict) -> None:
        digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:24]
        self.directory = Path(directory) / digest

    def load(self, name: str) -> np.ndarray | None:
        try:
            array = np.load(self.directory / f"{name}.npy", allow_pickle=False)
            kept = (self.directory / f"{name}.sha256").read_text()
        except (OSError, ValueError, EOFError):
            return None
        return array if checksum(array) == kept else None

    def save(self, name: str, array: np.ndarray) -> None:
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            partial = self.directory / f"{name}.partial.npy"
            np.save(partial, array, allow_pickle=False)
            os.replace(partial, self.directory / f"{name}.npy")
            digest = self.directory / f"{name}.sha256.partial"
            digest.write_text(checksum(array))
            os.replace(digest, self.directory / f"{name}.sha256")
        except OSError:
            pass  # no cache: the next start-up computes it again


def checksum(array: np.ndarray) -> str:
    """The SHA-256 of an array's dtype, shape and bytes."""
    digest = hashlib.sha256(f"{array.dtype.str}{array.shape}".encode())
    digest.update(np.ascontiguousarray(array).data)
    return digest.hexdigest()
