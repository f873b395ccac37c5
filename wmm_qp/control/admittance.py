"""The admittance filter of paper eq. 4-5, per Cartesian axis.

    M_d ddx_e + B_d dx_e + K_d x_e = f,        dx_d = dx_user + dx_e          (eq. 4, 5)

discretised implicitly (backward Euler on velocity and position), which is stable for
any time step and any M_d, B_d > 0, K_d >= 0:

    v+ = (M_d v / dt + f - K_d x) / (M_d / dt + B_d + K_d dt),     x+ = x + dt v+

With K_d = 0 an axis is pure damping: a steady force f gives the steady speed f / B_d.
The horizontal speed is capped at ``max_speed_m_s`` (v_xy scaled down to that norm, the
state itself, so nothing winds up): whatever the estimate says, a cane never leads
faster than a person walks with one.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from wmm_qp.admittance_step import admittance_step
from wmm_qp.compiled import F8, V, kernel
from wmm_qp.control.admittance_config import AdmittanceConfig


class AdmittanceState(NamedTuple):
    """The filter's state: offset x_e (m) and velocity dx_e (m/s) per world axis."""

    x_e_m: np.ndarray
    dx_e_m_s: np.ndarray

    @classmethod
    def rest(cls) -> AdmittanceState:
        return cls(np.zeros(3), np.zeros(3))


class AdmittanceFilter:
    """Per-axis implicit admittance: force (N, world) in, the next state out.

    The filter holds no state of its own: ``next(state, f)`` returns the state one step
    on, and the caller decides whether that step happened (a tick that holds the robot
    still keeps the old state, so the desired motion does not run ahead of the robot)."""

    def __init__(self, config: AdmittanceConfig, dt_s: float) -> None:
        if not np.isfinite(dt_s) or dt_s <= 0:
            raise ValueError(f"dt_s must be positive and finite, got {dt_s!r}")
        self.config = config
        self.dt_s = float(dt_s)
        self.M = np.asarray(config.M_d, dtype=float)
        self.B = np.asarray(config.B_d, dtype=float)
        self.K = np.asarray(config.K_d, dtype=float)
        self._den = self.M / self.dt_s + self.B + self.K * self.dt_s
        self.v_max = float(config.max_speed_m_s)

    def next(self, state: AdmittanceState, f_world_n: np.ndarray) -> AdmittanceState:
        """One step with force f (N): v+ = (M v / dt + f - K x) / (M / dt + B + K dt),
        x+ = x + dt v+, with ||v+_xy|| <= max_speed_m_s."""
        x, v = np.empty(3), np.empty(3)
        _step(self.M, self.K, self._den, self.dt_s, self.v_max, state.x_e_m, state.dx_e_m_s,
              np.asarray(f_world_n, dtype=float), x, v)  # fmt: skip
        return AdmittanceState(x, v)


# the tick's compiled step; the same function runs uncompiled in the recordings' metrics
_step = kernel((V, V, V, F8, F8, V, V, V, V, V))(admittance_step)
