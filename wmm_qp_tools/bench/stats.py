"""Statistics of tick durations."""

from __future__ import annotations

import numpy as np


def stats_us(samples_ns: np.ndarray | list[int]) -> dict[str, float]:
    """Median, p99, max and mean (us) of tick durations given in ns."""
    a = np.asarray(samples_ns, dtype=float) / 1e3
    if a.size == 0:
        nan = float("nan")
        return {"n": 0, "median_us": nan, "p99_us": nan, "max_us": nan, "mean_us": nan}
    return {
        "n": int(a.size),
        "median_us": float(np.median(a)),
        "p99_us": float(np.percentile(a, 99)),
        "max_us": float(np.max(a)),
        "mean_us": float(np.mean(a)),
    }
