"""The deadband on the force estimate (paper sec. 4.3), decided on the low-passed size of
the estimate with hysteresis so that sensor noise near the threshold does not pass in
bursts, and what passes undelayed."""

from __future__ import annotations

import math

import numpy as np

from wmm_qp.compiled import B1, BV, F8, V, kernel


def deadband(f: np.ndarray, width: float) -> np.ndarray:
    """The paper's deadband (sec. 4.3): an axis below ``width`` in magnitude is zero."""
    f = np.asarray(f)
    return np.where(np.abs(f) < width, 0.0, f)


class Deadband:
    """Per world axis: the estimate passes unchanged while the axis is *on*, else 0.

        a+ = a + (1 - exp(-dt / filter_s)) (|f| - a)       (the decision only)
        on <- a >= width_n,   off <- a < max(0, width_n - hysteresis_n)

    Why: the raw estimate carries about 0.4 N rms of noise. A per-tick threshold on it
    lets a push just below the width through on every tick the noise lifts it above
    (2.5 N against 3 N: 8-21 mm of travel in 10 s); the low-passed decision sees the
    push's level, and the hysteresis keeps an axis near the threshold from chattering.
    The decision low-passes the estimate's *size* |f|, not the signed estimate: a
    signed low-pass lags an oscillating push (at 0.5 Hz by atan(2 pi 0.5 0.2) = 32 deg)
    and turned the axis off after each zero crossing of the force instead of around it,
    cutting the start of every half-period: the output lagged the force by 21.5 deg. The
    size of a push that swings stays above the width through its zero crossings, so it
    passes whole. What passes is the raw estimate, so a real push is followed as
    before, from a slightly later onset (the filter's lag to the threshold).
    ``filter_s = 0`` and ``hysteresis_n = 0`` give the paper's per-tick deadband.
    """

    def __init__(self, width_n: float, filter_s: float, hysteresis_n: float) -> None:
        if not (width_n >= 0 and filter_s >= 0 and hysteresis_n >= 0):
            raise ValueError(
                f"deadband: width, filter time and hysteresis must be >= 0, got"
                f" {width_n!r}, {filter_s!r}, {hysteresis_n!r}"
            )
        self.width_n = float(width_n)
        self.filter_s = float(filter_s)
        self.off_n = max(0.0, float(width_n - hysteresis_n))
        self.f_lp_n = np.zeros(3)
        self.on = np.zeros(3, dtype=bool)
        self._started = False

    def reset(self) -> None:
        self.f_lp_n[:] = 0.0
        self.on[:] = False
        self._started = False

    def apply(self, f_world_n: np.ndarray, dt_s: float) -> np.ndarray:
        """This tick's admittance input (N) for the raw estimate ``f_world_n`` (a new array)."""
        filtered = self.filter_s > 0 and self._started
        alpha = 1.0 - math.exp(-dt_s / self.filter_s) if filtered else 1.0
        self._started = True
        out = np.empty(3)
        _deadband_step(
            np.asarray(f_world_n, dtype=float), filtered, alpha, self.width_n, self.off_n,
            self.f_lp_n, self.on, out,
        )  # fmt: skip
        return out


@kernel((V, B1, F8, F8, F8, V, BV, V))
def _deadband_step(
    f, filtered, alpha, width_n, off_n, f_lp, on, out
):  # pragma: no cover - compiled
    """:meth:`Deadband.apply` per axis, ``f_lp`` (the low-passed |f|) and ``on`` updated
    in place: f_lp += alpha (|f| - f_lp) (filtered, else f_lp = |f|); on = f_lp >=
    (off_n if on else width_n); out = f where on, else 0."""
    for i in range(3):
        if filtered:
            f_lp[i] += alpha * (abs(f[i]) - f_lp[i])
        else:
            f_lp[i] = abs(f[i])
        level = f_lp[i]
        on[i] = level >= off_n if on[i] else level >= width_n
        out[i] = f[i] if on[i] else 0.0
