"""Joint torque limits on the linearised quasi-static torque (mink has none).

tau_s(q) = g(q) - J_m^T f_ext is the torque the arm's motors supply to hold still
against gravity and the force f_ext (N, world) acting ON the robot at the end effector
(tau = M ddq + C dq + g - J^T f_ext at rest). After a horizon T at velocity dq, with the
load changing at its current rate r = d tau_s/dt|_f = -J_m^T df_ext/dt,

    tau_s(q + dq T, f + df T) ~ tau_s(q) + (d tau_s/dq) dq T + r T,

which must lie in [-s tau_lim, s tau_lim] (s = ``margin``, tau_lim = robot.params.tau_lim_nm):

    +(d tau_s/dq) T dq <=  s tau_lim - tau_s(q) - max(r, 0) T
    -(d tau_s/dq) T dq <=  s tau_lim + tau_s(q) + min(r, 0) T

tau_s(q) is taken as the torque the arm holds now (``Configuration.tau_held_nm``): where the
robot measures its joint torques, the larger in magnitude of the model's and the
measured one, joint by joint. The estimate reaches a sudden load at the observer's
20 1/s; in between, the joint carries more than the model says (a stumble onto the
handle while walking: joint 2 saturated at 0.95 tau_lim by the model's count).

Only the part of r that tightens a row is used (a load that is going away never
licenses a motion that loads the joint more). T = max(``horizon_s``, dt). With T = dt
and r = 0 this is the one-tick bound: tau(q + dq dt) within the limits. Why a longer horizon: with
T = dt the bound is inactive until the torque is one tick from the limit, and a load
that keeps growing then asks the whole reconfiguration speed of the robot within one
tick (a velocity step: the acceleration torque saturates the joints the bound was
protecting). With T the bound acts as a velocity damper: the torque approaches the
limit no faster than (limit - torque) / T, and the robot's counter-motion against a
growing load builds up over about T. The load rate r makes that approach end at the
limit, not r T past it.

The load rate r is used only with ``load_rate`` (the controller then estimates it).

A row whose right side is negative is already violated (or predicted to be within
T); the stack softens it to 0 (no worse than now, softening ``NO_WORSE``) and solves a
recovery level first that brings it back as fast as the other bounds allow.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.compiled import F8, M, V, kernel
from wmm_qp.control.stack.constraint import Constraint, Inequalities, Names
from wmm_qp.options import CheckedOptions, option


class TorqueLimit(Constraint):
    """Linearised static-torque bound on the seven arm joints (14 rows)."""

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        margin: float = option(0.95, "torque bound as a fraction of tau_lim", lo=1e-6, hi=1.0)
        horizon_s: float = option(
            0.0, "look-ahead T of tau_s(q + dq T, f + df T); below one control tick it is one"
            " tick", unit="s", nonnegative=True,
        )  # fmt: skip
        load_rate: bool = option(False, "also extrapolate the load at its estimated rate")

    def __init__(self, robot, options: Options | None = None) -> None:
        n_arm = len(robot.params.arm_joints)
        super().__init__(robot.nq)
        self.options = options = options or self.Options()
        self.margin = float(options.margin)
        self.horizon_s = float(options.horizon_s)
        self.needs_load_rate = bool(options.load_rate)
        self.tau_max_nm = self.margin * np.asarray(robot.params.tau_lim_nm, dtype=float)
        self._joints = tuple(robot.params.arm_joints)
        self._no_rate = np.zeros(n_arm)

    def names(self) -> Names:
        return Names(
            rows=tuple(f"{n}_torque_{s}" for s in ("upper", "lower") for n in self._joints)
        )

    def compute(self, configuration, dt: float, out: Inequalities | None = None) -> Inequalities:
        out = self.output(out)
        c = configuration
        rate = c.tau_s_rate_nm_s if self.needs_load_rate else self._no_rate
        torque_rows(c.dtau_s_dq, c.tau_held_nm, rate, max(self.horizon_s, dt), self.tau_max_nm,
                    out.G, out.h)  # fmt: skip
        return out


@kernel((M, V, V, F8, V, M, V))
def torque_rows(dtau, tau, rate, T, tau_max, G, h):  # pragma: no cover - compiled
    """The 2n rows of ``TorqueLimit`` into G, h (n = 7 arm joints; compiled: a dozen
    numpy calls in one): G = [T dtau; -T dtau], h = [s tau_lim - tau_s - max(r T, 0);
    s tau_lim + tau_s + min(r T, 0)] (r = 0 without the load rate)."""
    n, m = dtau.shape
    for i in range(n):
        for k in range(m):
            g = dtau[i, k] * T
            G[i, k] = g
            G[n + i, k] = -g
        r = rate[i] * T
        h[i] = tau_max[i] - tau[i] - max(r, 0.0)
        h[n + i] = tau_max[i] + tau[i] + min(r, 0.0)
