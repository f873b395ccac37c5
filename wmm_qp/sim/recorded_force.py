"""A force recorded over time (a person's push), read from a CSV file.

The file has a header ``t_s,fx_n,fy_n,fz_n`` (or ``time,fx,fy,fz``), then one sample a
line: the time (s, from the segment's start) and the force (N, world frame). Lines that
start with ``#`` and blank lines are skipped. Between samples the force is interpolated
linearly; before the first and after the last sample it is zero.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

HEADERS = (("t_s", "fx_n", "fy_n", "fz_n"), ("time", "fx", "fy", "fz"))


class RecordedForce:
    """Samples (t_i, f_i) of a force, t_i increasing (s), f_i in N (world frame)."""

    def __init__(self, times_s: np.ndarray, forces_world_n: np.ndarray, source: str = "") -> None:
        t = np.asarray(times_s, dtype=float)
        f = np.asarray(forces_world_n, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise ValueError("needs at least 2 samples")
        if f.shape != (t.size, 3):
            raise ValueError(f"forces must be {t.size} rows of 3 numbers, got shape {f.shape}")
        if not (np.isfinite(t).all() and np.isfinite(f).all()):
            raise ValueError("every time and force must be finite")
        if t[0] < 0.0:
            raise ValueError(f"times count from the segment's start: the first is {t[0]:g} s")
        if np.any(np.diff(t) <= 0.0):
            raise ValueError("times must increase from sample to sample")
        self.times_s = t
        self.forces_world_n = f
        self.source = source

    @property
    def end_s(self) -> float:
        """Time of the last sample (s, from the segment's start)."""
        return float(self.times_s[-1])

    def peak_world_n(self) -> tuple[float, float, float]:
        """The sample of largest magnitude (N): the segment's force for summaries."""
        k = int(np.argmax(np.linalg.norm(self.forces_world_n, axis=1)))
        return tuple(float(v) for v in self.forces_world_n[k])

    def at(self, tau_s: float) -> np.ndarray:
        """The force (N) at ``tau_s`` seconds after the segment's start: linear between
        samples, zero outside them."""
        t = self.times_s
        if tau_s < t[0] or tau_s > t[-1]:
            return np.zeros(3)
        k = min(int(np.searchsorted(t, tau_s, side="right")) - 1, t.size - 2)
        w = (tau_s - t[k]) / (t[k + 1] - t[k])
        return (1.0 - w) * self.forces_world_n[k] + w * self.forces_world_n[k + 1]

    @classmethod
    def from_csv(cls, path: str | Path) -> RecordedForce:
        """Read a CSV file; every problem is a one-line ValueError naming the line."""
        path = Path(path)
        if not path.is_file():
            raise ValueError("file not found")
        try:
            text = path.read_text()
        except UnicodeDecodeError as exc:
            raise ValueError("not a text file") from exc
        rows: list[tuple[int, list[str]]] = [
            (n, [c.strip() for c in line.split(",")])
            for n, line in enumerate(text.splitlines(), start=1)
            if line.strip() and not line.lstrip().startswith("#")
        ]
        if not rows:
            raise ValueError(f"empty: expected the header {','.join(HEADERS[0])} and samples")
        n, header = rows[0]
        if tuple(c.lower() for c in header) not in HEADERS:
            want = " or ".join(",".join(h) for h in HEADERS)
            raise ValueError(f"line {n}: expected the header {want}, got {','.join(header)!r}")
        values = []
        for n, cells in rows[1:]:
            if len(cells) != 4:
                raise ValueError(
                    f"line {n}: expected 4 columns ({','.join(header)}), got {len(cells)}"
                )
            try:
                row = [float(c) for c in cells]
            except ValueError:
                raise ValueError(f"line {n}: not a number in {','.join(cells)!r}") from None
            for name, v in zip(header, row, strict=True):
                if not math.isfinite(v):
                    raise ValueError(f"line {n}: {name} is {v}; every value must be finite")
            if values and row[0] <= values[-1][0]:
                raise ValueError(f"line {n}: time {row[0]:g} s is not after the previous"
                                 f" {values[-1][0]:g} s (times must increase)")  # fmt: skip
            values.append(row)
        if len(values) < 2:
            raise ValueError(f"needs at least 2 samples, has {len(values)}")
        data = np.asarray(values)
        if data[0, 0] < 0.0:
            raise ValueError(f"line {rows[1][0]}: times count from the segment's start_s,"
                             f" the first is {data[0, 0]:g} s")  # fmt: skip
        return cls(data[:, 0], data[:, 1:], source=str(path))
