"""Rows: bandits of one class whose arrays are stacked along a first axis, one row per bandit.

An algorithm that names its arrays (``Bandit.batch_arrays``) writes its maths once, over rows
(``_choose_rows``, ``_learn_rows``): ``Rows.stack`` serves a batch of many bandits
(``bandits.batch``), ``Rows.alone`` a bandit by itself (its arrays seen as one row), so the
two run the same numpy code. After ``stack``, each bandit's arrays are views of its row of the
stacked arrays: whatever either side writes in place, the other sees. A bandit that replaces
an array (``load_state_dict``) leaves the stack; ``linked`` says so and the batch restacks.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from bandits._core import Bandit


class Rows:
    """Bandits of one class, with equal array shapes, as rows.

    ``rows.<array>`` is a stacked array (runs first), ``rows.<param>`` the parameter of each
    row (``_row_params``) as a float array; ``members``, ``rngs`` and ``ties`` are per row.
    """

    def __init__(self, members: Sequence[Bandit], arrays: dict[str, np.ndarray]) -> None:
        self.members = list(members)
        self.rngs = [b._rng for b in self.members]
        self.ties = [b.ties for b in self.members]
        rows = [b._row_params() for b in self.members]
        for key in rows[0]:
            setattr(self, key, np.array([row[key] for row in rows], dtype=float))
        for name, array in arrays.items():
            setattr(self, name, array)

    @classmethod
    def alone(cls, bandit: Bandit) -> Rows:
        """One bandit as a single row: views of its own arrays (kept on the bandit until it
        replaces them)."""
        names = bandit.batch_arrays
        kept = getattr(bandit, "_alone", None)
        if kept is not None and kept._source is getattr(bandit, names[0]):
            return kept
        rows = cls([bandit], {name: getattr(bandit, name)[None] for name in names})
        rows._source = getattr(bandit, names[0])
        bandit._alone = rows
        return rows

    @classmethod
    def stack(cls, members: Sequence[Bandit]) -> Rows:
        """Stack the members' arrays (copies) and make each member's arrays views of its row.

        Arrays that grow (``batch_grows``: one entry per tree node) are stacked at the longest
        member's length; the entries past a member's own length are spare room, holding the
        class's ``batch_fill`` values (0 where it names none).
        """
        names = members[0].batch_arrays
        length = max(len(getattr(b, names[0])) for b in members) if members[0].batch_grows else 0
        arrays = {}
        for name in names:
            parts = [getattr(b, name) for b in members]
            if length:
                parts = [
                    _padded(part, length, members[0].batch_fill.get(name, 0)) for part in parts
                ]
            arrays[name] = np.stack(parts)
        rows = cls(members, arrays)
        rows._link()
        return rows

    def regrow(self, length: int) -> None:
        """Give every row of growing arrays room for ``length`` entries (keeping what they
        hold) and make the members' arrays views of the new rows."""
        for name in self.members[0].batch_arrays:
            old = getattr(self, name)
            fill = self.members[0].batch_fill.get(name, 0)
            new = np.full((old.shape[0], length, *old.shape[2:]), fill, dtype=old.dtype)
            new[:, : old.shape[1]] = old
            setattr(self, name, new)
        self._link()
        self._source = getattr(self.members[0], self.members[0].batch_arrays[0])

    def _link(self) -> None:
        for i, b in enumerate(self.members):
            for name in b.batch_arrays:
                setattr(b, name, getattr(self, name)[i])

    def linked(self) -> bool:
        """Whether every member's arrays are still views of the stacked ones (a bandit
        replaces its arrays all together, in ``load_state_dict``: the first one tells)."""
        names = self.members[0].batch_arrays
        if not names:
            return True
        first = getattr(self, names[0])
        return all(getattr(b, names[0]).base is first for b in self.members)

    def t(self) -> np.ndarray:
        """Each row's number of rewards received."""
        return np.array([b.t for b in self.members], dtype=float)

    def __getattr__(self, name: str) -> Any:
        """Only for names that are neither an array nor a parameter (those are attributes)."""
        raise AttributeError(f"rows have no array or parameter {name!r}")


def _padded(array: np.ndarray, length: int, fill: float) -> np.ndarray:
    """``array`` lengthened to ``length`` entries along its first axis, the new ones ``fill``."""
    if len(array) == length:
        return array
    padded = np.full((length, *array.shape[1:]), fill, dtype=array.dtype)
    padded[: len(array)] = array
    return padded
