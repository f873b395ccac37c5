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

in least squares. With a rated load F_r (``rated_load_n``) the prediction is made for
the larger of the estimate's downward part and F_r (tau_s at f = (f_x, f_y, min(f_z,
-F_r))): the arm reconfigures for the rated load before it arrives, so neither the
observer's lag nor a blind hold (a braking tick without readings) meets an arm that
cannot carry it. The hard torque bound stays on the estimate (it must not forbid what
the present load allows). In the strict hierarchy it sits below the end-effector task and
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

    def __init__(
        self, robot, margin: float = 0.85, horizon_s: float = 0.5, rated_load_n: float = 0.0
    ) -> None:
        if not 0 < margin <= 1:
            raise ValueError(f"margin must be in (0, 1], got {margin!r}")
        if not (np.isfinite(horizon_s) and horizon_s > 0):
            raise ValueError(f"horizon_s must be positive, got {horizon_s!r}")
        if not (np.isfinite(rated_load_n) and rated_load_n >= 0):
            raise ValueError(f"rated_load_n must be >= 0 and finite, got {rated_load_n!r}")
        self.margin = float(margin)
        self.horizon_s = float(horizon_s)
        self.rated_load_n = float(rated_load_n)
        self.tau_max_nm = self.margin * np.asarray(robot.params.tau_lim_nm, dtype=float)

    def rows(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        """(A, b): A (k x 10), b (k, Nm); k = 0 when every joint has headroom."""
        T = self.horizon_s
        tau = configuration.tau_s_nm
        f = configuration.f_ext_world_n
        rated = self.rated_load_n > 0 and f[2] > -self.rated_load_n
        if rated:
            f_r = np.array((f[0], f[1], -self.rated_load_n))
            tau = configuration.static_torque_at(f_r, derivative=False)[0]
        r = configuration.tau_s_rate_nm_s
        # only the growth of |tau| counts
        rising = np.where(np.sign(r) == np.sign(tau), r, 0.0)
        tau_p = tau + rising * T
        over = np.abs(tau_p) > self.tau_max_nm
        if not over.any():
            return np.zeros((0, configuration.J.shape[1])), np.zeros(0)
        dtau = configuration.static_torque_at(f_r)[1] if rated else configuration.dtau_s_dq
        A = dtau[over] * T
        b = np.sign(tau_p[over]) * self.tau_max_nm[over] - tau_p[over]
        return A, b
