"""Generalized-momentum observer (De Luca and Mattone 2003; Haddadin et al. 2017)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from wmm_qp.estimation.base import ForceObserver
from wmm_qp.robot import N_ARM, N_BASE
from wmm_qp.robot.model import arm_mass


class MomentumObserver(ForceObserver):
    """The residual

        r(t) = K_O ( p(t) - p(0) - int_0^t (tau_m + C_hat^T dq - g_hat - F_hat + r) ds ),
        p = M_hat(q) dq,

    obeys dr/dt = K_O (tau_ext - r) for an exact model (since dM/dt = C + C^T), so
    tau_d = r; K_O = pole_1_s I puts every pole at pole_1_s in every configuration.

    Discretization: the integral by the rectangle rule at the new sample, with r implicit:
    r_k = K (p_k - p_0 - I_{k-1} - dt beta_k) / (1 + K dt), I_k = I_{k-1} + dt (beta_k + r_k),
    stable for any K dt > 0 (the recursion's pole is 1 / (1 + K dt)).
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.K = float(self.cfg.pole_1_s)
        self._p0 = np.zeros(N_ARM)
        self._int = np.zeros(N_ARM)
        self._r = np.zeros(N_ARM)

    def _reset(self) -> None:
        self._p0[:] = 0.0
        self._int[:] = 0.0
        self._r[:] = 0.0

    def _update(self, q_m, dq_m, tau_m, dt, first):
        self._q[N_BASE:] = q_m
        self._v[N_BASE:] = dq_m
        m, d = self.robot.pin_model, self.robot.pin_data
        M = arm_mass(pin.crba(m, d, self._q))
        C = pin.computeCoriolisMatrix(m, d, self._q, self._v)[N_BASE:, N_BASE:]
        g = pin.computeGeneralizedGravity(m, d, self._q)[N_BASE:]
        p = M @ dq_m
        if first:
            self._p0[:] = p
            self._int[:] = 0.0
            self._r[:] = 0.0
            return self._r
        beta = tau_m + C.T @ dq_m - g - self._friction(dq_m)
        K = self.K
        self._r[:] = K * (p - self._p0 - self._int - dt * beta) / (1.0 + K * dt)
        self._int += dt * (beta + self._r)
        return self._r
