"""The admittance's step as plain Python: compiled for the control tick
(``control/admittance.py``), called as it is where no compiler may load (the metrics of a
recording read back, ``records/metrics.py``)."""

from __future__ import annotations

import math


def admittance_step(M, K, den, dt, v_max, x_e, dx_e, f, x, v) -> None:
    """One implicit-Euler step of M ddx + B dx + K x = f per axis into x, v:
    v+ = (M v / dt + f - K x) / den, den = M / dt + B + K dt, x+ = x + dt v+, the
    horizontal speed capped at v_max (numpy's order of operations)."""
    for i in range(3):
        v[i] = (M[i] * dx_e[i] / dt + f[i] - K[i] * x_e[i]) / den[i]
    s2 = v[0] * v[0] + v[1] * v[1]
    if s2 > v_max * v_max:
        scale = v_max / math.sqrt(s2)
        v[0] *= scale
        v[1] *= scale
    for i in range(3):
        x[i] = x_e[i] + dt * v[i]
