"""The torque-headroom task: reconfigure, inside the end-effector task's null space,
before a growing load reaches the torque bound.

The hard torque bound (limits/torque.py) acts one tick ahead: on its own it waits
until a joint is at s tau_lim and then needs the whole reconfiguration at once, a
velocity step whose acceleration torque saturates the joint (limits/
acceleration_torque.py then forbids the step, and the end-effector task is lost). This
task looks further: the quasi-static torque predicted over a horizon T with the load
growing at its estimated rate r = -J_m^T df_ext/dt,

    tau_p = tau_s(q) + r T,

and for every joint whose prediction is past s_p tau_lim (s_p = ``margin``, below the
hard bound's margin) asks the rate that brings it back to s_p tau_lim within T:

    (d tau_s/dq) T dq = s_p tau_lim - tau_p          (tau_p > +s_p tau_lim)
    (d tau_s/dq) T dq = -s_p tau_lim - tau_p         (tau_p < -s_p tau_lim)

in least squares. In the strict hierarchy it sits below the end-effector task and
above FEAE, so it only uses the null space of the end-effector task: the base moves
under the handle and the arm folds while the handle stays where the admittance puts
it. Only the part of r that raises |tau| is used. A joint with headroom gives no row,
so with no joint near its bound the task is empty and hqp is eq. 2 (the identity of
test_controllers.py).
"""

from __future__ import annotations

import numpy as np


class TorqueHeadroomTask:
    """Rows (A, b) of ||A dq - b||^2 for the joints whose predicted torque is too high."""

    def __init__(self, robot, margin: float = 0.85, horizon_s: float = 0.5) -> None:
        if not 0 < margin <= 1:
            raise ValueError(f"margin must be in (0, 1], got {margin!r}")
        if not (np.isfinite(horizon_s) and horizon_s > 0):
            raise ValueError(f"horizon_s must be positive, got {horizon_s!r}")
        self.margin = float(margin)
        self.horizon_s = float(horizon_s)
        self.tau_max_nm = self.margin * np.asarray(robot.params.tau_lim_nm, dtype=float)

    def rows(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        """(A, b): A (k x 10), b (k, Nm); k = 0 when every joint has headroom."""
        T = self.horizon_s
        tau = configuration.tau_s_nm
        r = configuration.tau_s_rate_nm_s
        # only the growth of |tau| counts
        rising = np.where(np.sign(r) == np.sign(tau), r, 0.0)
        tau_p = tau + rising * T
        over = np.abs(tau_p) > self.tau_max_nm
        A = configuration.dtau_s_dq[over] * T
        b = np.sign(tau_p[over]) * self.tau_max_nm[over] - tau_p[over]
        return A, b
