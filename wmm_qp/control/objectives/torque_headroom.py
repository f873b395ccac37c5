"""The torque headroom: the arm reconfigures before a growing load reaches its bound.

It works inside the end effector's null space, ahead of the hard torque bound.

The hard torque bound (constraints/torque.py) acts one tick ahead: on its own it waits
until a joint is at s tau_lim and then needs the whole reconfiguration at once, a
velocity step whose acceleration torque saturates the joint (constraints/
acceleration_torque.py then forbids the step, and the end-effector objective is lost). This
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
the present load allows). In the default strict stack it shares the second level with
FEAE (weighted by [controller] ``headroom_damping``), so it only uses the null space of
the end-effector objective: the base moves
under the handle and the arm folds while the handle stays where the admittance puts
it. Only the part of r that raises |tau| is used. A joint with headroom gives no row,
so with no joint near its bound the objective is empty and hqp is eq. 2 (the identity
of test_controllers.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.compiled import F8, M, V, kernel
from wmm_qp.control.stack.objective import Objective
from wmm_qp.options import CheckedOptions, option


class TorqueHeadroom(Objective):
    """Rows (A, b) of ||A dq - b||^2 for the joints whose predicted torque is too high."""

    needs_load_rate = True

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        margin: float = option(
            0.85, "predicted torque kept below this fraction of tau_lim", lo=1e-6, hi=1.0
        )
        horizon_s: float = option(
            0.5, "prediction horizon T (load extrapolated at its rate)", unit="s", positive=True
        )
        rated_load_n: float = option(
            0.0, "also keep the arm able to carry this vertical load (N, downward); 0 = the"
            " estimate only", unit="N", nonnegative=True,
        )  # fmt: skip

    def __init__(self, robot, options: Options | None = None, weight: float | None = None):
        super().__init__(weight)
        self.options = o = options or self.Options()
        self.margin = float(o.margin)
        self.horizon_s = float(o.horizon_s)
        self.rated_load_n = float(o.rated_load_n)
        self.tau_max_nm = self.margin * np.asarray(robot.params.tau_lim_nm, dtype=float)
        self._empty = (np.zeros((0, robot.nq)), np.zeros(0))

    def rows(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        """(A, b): A (k x 10), b (k, Nm); k = 0 when every joint has headroom."""
        state = configuration
        tau = state.tau_s_nm
        f = state.f_ext_world_n
        rated = self.rated_load_n > 0 and f[2] > -self.rated_load_n
        if rated:
            f_r = np.array((f[0], f[1], -self.rated_load_n))
            tau = state.static_torque_at(f_r, derivative=False)[0]
        tau_p = _predicted(tau, state.tau_s_rate_nm_s, self.horizon_s, self.tau_max_nm)
        if tau_p is None:
            return self._empty
        dtau = state.static_torque_at(f_r)[1] if rated else state.dtau_s_dq
        return _over_rows(dtau, tau_p, self.horizon_s, self.tau_max_nm)


@kernel((V, V, F8, V))
def _predicted(tau, r, T, tau_max):  # pragma: no cover - compiled
    """tau_p = tau + r' T with r' = r where it raises |tau| (sign(r) = sign(tau)), else
    0; None when |tau_p| <= tau_max on every joint."""
    tau_p = np.empty(tau.size)
    over = False
    for i in range(tau.size):
        rising = r[i] if np.sign(r[i]) == np.sign(tau[i]) else 0.0
        tau_p[i] = tau[i] + rising * T
        over |= abs(tau_p[i]) > tau_max[i]
    return tau_p if over else None


@kernel((M, V, F8, V))
def _over_rows(dtau, tau_p, T, tau_max):  # pragma: no cover - compiled
    """The rows of the joints with |tau_p| > tau_max: A = (d tau_s/dq) T, b = sign(tau_p)
    tau_max - tau_p."""
    k = 0
    for i in range(tau_p.size):
        k += abs(tau_p[i]) > tau_max[i]
    A = np.empty((k, dtau.shape[1]))
    b = np.empty(k)
    row = 0
    for i in range(tau_p.size):
        if abs(tau_p[i]) > tau_max[i]:
            for j in range(dtau.shape[1]):
                A[row, j] = dtau[i, j] * T
            b[row] = np.sign(tau_p[i]) * tau_max[i] - tau_p[i]
            row += 1
    return A, b
