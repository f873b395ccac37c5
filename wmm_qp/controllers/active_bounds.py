"""The names of the bounds active at a solution, built when first read."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class ActiveBounds(Sequence):
    """The tuple of active bound names (``ControlOutput.active_bounds``), kept as the
    index arrays of the test and named on first use: the closed loop only counts them
    each tick (``len`` costs nothing), users and tests read the names.

    Names: a box entry i is ``<pos_names[i]>_upper`` / ``_lower`` where the position bound
    is the tighter one (``from_pos[i]``), else the speed name; a row k is ``row_names[k]``;
    upper entries first, then lower, then rows (the order ``Bounds.active`` always gave).
    It compares, hashes, adds and prints as that tuple.
    """

    __slots__ = ("_up", "_lo", "_rows", "_from_pos", "_pos", "_speed", "_row_names", "_n", "_t")

    def __init__(
        self,
        up: np.ndarray,
        lo: np.ndarray,
        rows: np.ndarray,
        from_pos: np.ndarray,
        pos_names: Sequence[str],
        speed_names: Sequence[str],
        row_names: Sequence[str],
    ) -> None:
        self._up, self._lo, self._rows = up, lo, rows
        self._from_pos, self._pos, self._speed = from_pos, pos_names, speed_names
        self._row_names = row_names
        self._n = len(up) + len(lo) + len(rows)
        self._t: tuple[str, ...] | None = None

    def names(self) -> tuple[str, ...]:
        """The names as a plain tuple (built once)."""
        t = self._t
        if t is None:
            pos, speed, from_pos = self._pos, self._speed, self._from_pos
            out = [(pos if from_pos[i] else speed)[i] + "_upper" for i in self._up.tolist()]
            out += [(pos if from_pos[i] else speed)[i] + "_lower" for i in self._lo.tolist()]
            row_names = self._row_names
            out += [row_names[i] for i in self._rows.tolist()]
            t = self._t = tuple(out)
        return t

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, i):
        return self.names()[i]

    def __iter__(self):
        return iter(self.names())

    def __contains__(self, name) -> bool:
        return name in self.names()

    def __eq__(self, other) -> bool:
        if isinstance(other, ActiveBounds):
            return self.names() == other.names()
        if isinstance(other, tuple):
            return self.names() == other
        return NotImplemented

    def __hash__(self) -> int:
        return hash(self.names())

    def __add__(self, other):
        if isinstance(other, (tuple, ActiveBounds)):
            return self.names() + tuple(other)
        return NotImplemented

    def __radd__(self, other):
        if isinstance(other, tuple):
            return other + self.names()
        return NotImplemented

    def __repr__(self) -> str:
        return repr(self.names())
