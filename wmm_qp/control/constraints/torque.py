"""Joint torque limits on the linearised quasi-static torque (mink has none).

tau_s(q) = g(q) - J_m^T f_ext is the torque the arm's motors supply to hold still
against gravity and the force f_ext (N, world) acting ON the robot at the end effector
(tau = M ddq + C dq + g - J^T f_ext at rest). After a horizon T at velocity dq, with the
load changing at its current rate r = d tau_s/dt|_f = -J_m^T df_ext/dt,

    tau_s(q + dq T, f + df T) ~ tau_s(q) + (d tau_s/dq) dq T + r T,

which must lie in [-s tau_lim, s tau_lim] (s = ``margin``, tau_lim = robot.params.tau_lim_nm):

    +(d tau_s/dq) T dq <=  s tau_lim - tau_s(q) - max(r, 0) T
    -(d tau_s/dq) T dq <=  s tau_lim + tau_s(q) + min(r, 0) T

Only the part of r that tightens a row is used (a load that is going away never
licenses a motion that loads the joint more). T = max(``horizon_s``, dt). With T = dt
and r = 0 this is the one-tick bound of DESIGN.md sec. 3. Why a longer horizon: with
T = dt the bound is inactive until the torque is one tick from the limit, and a load
that keeps growing then asks the whole reconfiguration speed of the robot within one
tick (a velocity step: the acceleration torque saturates the joints the bound was
protecting). With T the bound acts as a velocity damper: the torque approaches the
limit no faster than (limit - torque) / T, and the robot's counter-motion against a
growing load builds up over about T. The load rate r makes that approach end at the
limit, not r T past it.

A row whose right side is negative is already violated (or predicted to be within
T); ``compute_rows`` then softens it to 0 (no worse than now) and reports it in
``violated`` (the controllers add a recovery level that brings it back as fast as the
other bounds allow).
"""

from __future__ import annotations

import numpy as np

from wmm_qp.control.constraints.limit import VelocityLimit


class TorqueLimit(VelocityLimit):
    """Linearised static-torque bound on the seven arm joints (14 rows)."""

    def __init__(self, robot, margin: float = 0.95, horizon_s: float = 0.0) -> None:
        if not 0 < margin <= 1:
            raise ValueError(f"margin must be in (0, 1], got {margin!r}")
        if not (np.isfinite(horizon_s) and horizon_s >= 0):
            raise ValueError(f"horizon_s must be >= 0 and finite, got {horizon_s!r}")
        self.margin = float(margin)
        self.horizon_s = float(horizon_s)
        self.tau_max_nm = self.margin * np.asarray(robot.params.tau_lim_nm, dtype=float)
        self._names = list(robot.params.arm_joints)
        n_arm = len(self._names)
        self._G = np.zeros((2 * n_arm, robot.nq))
        self.h_raw = np.zeros(2 * n_arm)  # before softening (negative = violated)
        self.violated = np.zeros(2 * n_arm, dtype=bool)

    def row_names(self) -> list[str]:
        return [f"{n}_torque_upper" for n in self._names] + [
            f"{n}_torque_lower" for n in self._names
        ]

    def compute_rows(self, configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        n = len(self._names)
        T = max(self.horizon_s, dt)
        tau = configuration.tau_s_nm
        rate_t = configuration.tau_s_rate_nm_s * T
        np.multiply(configuration.dtau_s_dq, T, out=self._G[:n])
        np.negative(self._G[:n], out=self._G[n:])
        self.h_raw[:n] = self.tau_max_nm - tau - np.maximum(rate_t, 0.0)
        self.h_raw[n:] = self.tau_max_nm + tau + np.minimum(rate_t, 0.0)
        self.violated = self.h_raw < 0.0
        return self._G, np.maximum(self.h_raw, 0.0)
