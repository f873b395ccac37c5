"""The load envelope: the arm stays where it could carry the rated support load.

A cane must be able to take its user's weight at any moment, not only the load it feels
now. With the rated load L (robot file, ``[arm] rated_support_load_n``) the enveloping
force at the end effector is the estimate with its downward part raised to at least L,

    f_env = [f_x, f_y, min(f_z, -L)]     (N, world, on the robot),

and its quasi-static torque tau_env(q) = g(q) - J_m^T f_env. Over a horizon T at dq,

    |tau_env(q) + (d tau_env/dq) T dq| <= s tau_lim          (s = ``margin``)

as 14 rows, like the torque bound (constraints/torque.py) at f_env. T (``horizon_s``,
0.5 s) makes the rows a damper: tau_env approaches s tau_lim no faster than its distance
over T, so the arm slows down well within its acceleration limits and stops at the
envelope's edge instead of reaching it in a tick.

Where the base is stopped (a wall, a low table) and the user keeps leading, the arm alone
would follow and stretch out until it cannot hold a lean; these rows stop it where it
still can, the end-effector level is then held back by a bound (``primary_stuck``), and
the admittance's back-calculation stops the handle, as at a wall.

A row already broken at q (a start such as q0, which carries 50 N at 1.46 tau_lim on
joint 2) is held where it is: its right side is set to 0 (no worse than now) inside the
constraint, so it asks no recovery of the stack: the configuration is not the user's
emergency, and the torque bound and the headroom objective reconfigure as a load comes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.control.constraints.torque import torque_rows
from wmm_qp.control.stack.constraint import Constraint, Inequalities, Names
from wmm_qp.options import CheckedOptions, option


class LoadEnvelope(Constraint):
    """|tau_env(q) + (d tau_env/dq) T dq| <= s tau_lim on the seven arm joints (14 rows),
    tau_env the static torque with the rated support load added (module docstring).

    Args:
        robot: RobotModel; L is ``robot.params.rated_support_load_n`` unless given.
        margin: s, the fraction of tau_lim the enveloped torque may use.
        horizon_s: T of the prediction (at least one control tick).
        load_n: L override (N, >= 0; 0 = the robot file's).
    """

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        margin: float = option(
            0.9, "rated-load torque bound as a fraction of tau_lim", lo=1e-6, hi=1.0
        )
        horizon_s: float = option(
            0.5, "look-ahead T of the rated-load torque (a damper: the approach slows"
            " over T)", unit="s", nonnegative=True,
        )  # fmt: skip
        load_n: float = option(
            0.0, "rated support load; 0 = the robot file's rated_support_load_n", unit="N",
            nonnegative=True,
        )  # fmt: skip

    def __init__(self, robot, options: Options | None = None) -> None:
        n_arm = len(robot.params.arm_joints)
        super().__init__(robot.nq)
        self.options = options = options or self.Options()
        self.margin = float(options.margin)
        self.horizon_s = float(options.horizon_s)
        self.load_n = float(options.load_n or robot.params.rated_support_load_n)
        self.tau_max_nm = self.margin * np.asarray(robot.params.tau_lim_nm, dtype=float)
        self._joints = tuple(robot.params.arm_joints)
        self._f_env = np.zeros(3)
        self._no_rate = np.zeros(n_arm)

    def names(self) -> Names:
        return Names(
            rows=tuple(f"{n}_envelope_{s}" for s in ("upper", "lower") for n in self._joints)
        )

    def enveloping_force(self, f_ext_world_n: np.ndarray) -> np.ndarray:
        """f_env: the estimate with its downward part at least the rated load (N, world)."""
        f = self._f_env
        f[:] = f_ext_world_n
        f[2] = min(f[2], -self.load_n)
        return f

    def compute(self, configuration, dt: float, out: Inequalities | None = None) -> Inequalities:
        out = self.output(out)
        f = self.enveloping_force(configuration.f_ext_world_n)
        tau, dtau = configuration.static_torque_at(f)
        # the torque bound's rows at f_env, without a load rate; a broken row held at 0
        torque_rows(dtau, tau, self._no_rate, max(self.horizon_s, dt), self.tau_max_nm, out.G,
                    out.h)  # fmt: skip
        np.maximum(out.h, 0.0, out=out.h)
        return out
