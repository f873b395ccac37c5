"""The torque a velocity change costs: the arm's joint torque at the start of the tick.

Each joint of the arm has its own velocity servo (the Gen3's actuators, our plant's
joint loop), tuned to the inertia it sees: it reaches a new command within about T_a
(its velocity time constant), and the torque peak of a command change is at its start,
K_v,i (dq_i - dq_prev,i) (decentralised: joint i's servo reacts to joint i's change
only). Its gains are fixed, tuned once to the inertia at the robot's home
configuration q_home (robot.q0): K_v,i = M_ii(q_home) / T_a, whatever q is now. So

    tau_i(now) ~ tau_i(before) + K_v,i (dq_i - dq_prev,i),

tau_i(before) the torque the servo applies at the start of the tick: the measured one
where the robot gives it (``Configuration.tau_servo_nm``), which holds the servo's lag (with
its time constant the joint has not yet reached dq_prev, and the torque of that
acceleration is still applied; the quasi-static tau_s does not see it, and a bound
taken from tau_s let consecutive steps add up past the limit), else tau_s(q).

which must lie in [-s tau_lim, s tau_lim] (s = ``margin``):

    +K_v,i dq_i <=  s tau_lim - tau_i(before) + K_v,i dq_prev,i
    -K_v,i dq_i <=  s tau_lim + tau_i(before) - K_v,i dq_prev,i

M_ii (kg m^2) is the diagonal of the arm's block of the joint-space inertia, the arm on
a base at rest (the paper's Assumption 1: the base's own dynamics are separated; the
base follows its wheel speeds). Measured on our plant's servo at q0 (a velocity step
Delta on one joint): the peak is K_d Delta in the first millisecond, with
M_ii / K_d = 0.0108 ... 0.0149 s on joints 1-4 and 6, hence the default T_a = 0.011 s.
This is the complement of the quasi-static torque bound
(constraints/torque.py): that one holds only while accelerations are small, and this one
keeps them small where the torque has no room for them. Without it, a bound that
starts to act asks a velocity step and the servo's K_d term saturates the joint.

The box may exclude dq = 0 (the static torque alone is past s tau_lim, or the previous
command cannot be kept); the stack widens it to admit the reachable previous command
(softening ``ADMIT_PREVIOUS``), so the QP stays feasible.

Braking room. The margin s < 1 keeps (1 - s) tau_lim for what the decentralised model
misses (the other joints' steps coupling in). A joint whose static torque alone is past
s tau_lim would then be forbidden every change that loads it more, deceleration
included: moving with its load (a joint 2 folding under a payload), it could never
slow down, and it runs on into the static bound (seen in the campaign: joint 2 pinned
at 0.15 rad/s from 0.88 to 0.95 tau_lim, then a jump of the other joints saturated
it). Such a joint's box uses half of its remaining room to the real limit instead,

    |tau_i + K_v,i (dq_i - dq_prev,i)| <= |tau_i| + (tau_lim,i - |tau_i|) / 2,

so it can always brake, gently (at s = 1 nothing changes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wmm_qp.compiled import B1, I8, V, kernel
from wmm_qp.control.stack.constraint import ADMIT_PREVIOUS, Constraint, Inequalities, Names
from wmm_qp.options import CheckedOptions, option


class AccelerationTorqueLimit(Constraint):
    """|tau_i + K_v,i (dq_i - dq_prev,i)| bounded on the seven arm joints, as a box on
    the arm entries of dq (K_v is diagonal):

        dq_prev,i + (-s tau_lim - tau_i) / K_v,i <= dq_i <= dq_prev,i + (s tau_lim -
        tau_i) / K_v,i;  the base entries are free."""

    softening = ADMIT_PREVIOUS

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        margin: float = option(
            1.0, "acceleration-torque bound as a fraction of tau_lim", lo=1e-6, hi=1.0
        )
        time_constant_s: float = option(
            0.011, "velocity time constant T_a of the arm's low-level loop", unit="s",
            positive=True,
        )  # fmt: skip

    def __init__(self, robot, options: Options | None = None) -> None:
        super().__init__(robot.nq)
        self.options = options = options or self.Options()
        self.margin = float(options.margin)
        self.time_constant_s = float(options.time_constant_s)
        self.n_base = robot.n_base
        self.tau_max_nm = self.margin * np.asarray(robot.params.tau_lim_nm, dtype=float)
        self.k_v = np.diag(robot.mass_matrix(robot.q0[robot.n_base :])) / self.time_constant_s
        self._tau_lim_nm = np.asarray(robot.params.tau_lim_nm, dtype=float)
        self._names = tuple(f"{n}_accel_torque" for n in robot.joint_names)

    def names(self) -> Names:
        return Names(box=self._names)

    def compute(self, configuration, dt: float, out: Inequalities | None = None) -> Inequalities:
        out = self.output(out)
        _box(configuration.dq, configuration.tau_servo_nm, self.tau_max_nm, self._tau_lim_nm,
             self.k_v, self.margin < 1.0, self.n_base, out.lb, out.ub)  # fmt: skip
        return out


@kernel((V, V, V, V, V, B1, I8, V, V))
def _box(dq_prev, tau, tau_max_nm, tau_lim_nm, k_v, braking, nb, lo, hi):  # pragma: no cover
    """The box of ``AccelerationTorqueLimit`` into lo, hi (compiled: a dozen 7-element
    numpy operations in one call). Per arm joint i, the room s tau_lim,i, or past it
    (``braking``: s < 1 and |tau_i| >= s tau_lim,i) |tau_i| + max(tau_lim,i -
    |tau_i|, 0) / 2; lo = dq_prev + (-room - tau) / K_v, hi = dq_prev + (room -
    tau) / K_v; the base entries free."""
    for i in range(nb):
        lo[i], hi[i] = -math.inf, math.inf
    for i in range(tau.shape[0]):
        room = tau_max_nm[i]
        a = abs(tau[i])
        if braking and a >= room:
            room = a + 0.5 * max(tau_lim_nm[i] - a, 0.0)
        lo[nb + i] = dq_prev[nb + i] + (-room - tau[i]) / k_v[i]
        hi[nb + i] = dq_prev[nb + i] + (room - tau[i]) / k_v[i]
