"""Joint torque limits on the linearised quasi-static torque (mink has none).

tau_s(q) = g(q) - J_m^T f_ext is the torque the arm's motors supply to hold still
against gravity and the force f_ext (N, world) acting ON the robot at the end effector
(tau = M ddq + C dq + g - J^T f_ext at rest). After one tick at velocity dq,

    tau_s(q + dq dt) ~ tau_s(q) + (d tau_s/dq) dq dt,

which must lie in [-s tau_lim, s tau_lim] (s = ``margin``, tau_lim = robot.params.tau_lim_nm):

    +(d tau_s/dq) dt dq <=  s tau_lim - tau_s(q)
    -(d tau_s/dq) dt dq <=  s tau_lim + tau_s(q)

A row whose right side is negative is already violated at q; ``compute_rows`` then
softens it to 0 (no worse than now) and reports it in ``violated`` (the controllers
add a recovery level that brings it back as fast as the other bounds allow).
"""

from __future__ import annotations

import numpy as np

from wmm_qp.limits.limit import VelocityLimit


class TorqueLimit(VelocityLimit):
    """Linearised static-torque bound on the seven arm joints (14 rows)."""

    def __init__(self, robot, margin: float = 0.95) -> None:
        if not 0 < margin <= 1:
            raise ValueError(f"margin must be in (0, 1], got {margin!r}")
        self.margin = float(margin)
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
        D = configuration.dtau_s_dq * dt
        tau = configuration.tau_s_nm
        self._G[:n] = D
        self._G[n:] = -D
        self.h_raw[:n] = self.tau_max_nm - tau
        self.h_raw[n:] = self.tau_max_nm + tau
        self.violated = self.h_raw < 0.0
        return self._G, np.maximum(self.h_raw, 0.0)
