"""The torque a velocity change costs: the arm's joint torque at the start of the tick.

Each joint of the arm has its own velocity servo (the Gen3's actuators, our plant's
joint loop), tuned to the inertia it sees: it reaches a new command within about T_a
(its velocity time constant), and the torque peak of a command change is at its start,
K_v,i (dq_i - dq_prev,i) (decentralised: joint i's servo reacts to joint i's change
only). Its gains are fixed, tuned once to the inertia at the robot's home
configuration q_home (robot.q0): K_v,i = M_ii(q_home) / T_a, whatever q is now. So

    tau_i(now) ~ tau_s,i(q) + K_v,i (dq_i - dq_prev,i),

which must lie in [-s tau_lim, s tau_lim] (s = ``margin``):

    +K_v,i dq_i <=  s tau_lim - tau_s,i + K_v,i dq_prev,i
    -K_v,i dq_i <=  s tau_lim + tau_s,i - K_v,i dq_prev,i

M_ii (kg m^2) is the diagonal of the arm's block of the joint-space inertia, the arm on
a base at rest (the paper's Assumption 1: the base's own dynamics are separated; the
base follows its wheel speeds). Measured on our plant's servo at q0 (a velocity step
Delta on one joint): the peak is K_d Delta in the first millisecond, with
M_ii / K_d = 0.0108 ... 0.0149 s on joints 1-4 and 6, hence the default T_a = 0.011 s.
This is the complement of the quasi-static torque bound
(limits/torque.py): that one holds only while accelerations are small, and this one
keeps them small where the torque has no room for them. Without it, a bound that
starts to act asks a velocity step and the servo's K_d term saturates the joint.

The right sides may be negative (the static torque alone is past s tau_lim, or the
previous command cannot be kept); the controller softens them to a command that every
other bound allows (``Controller.bounds``), so the QP stays feasible.

Braking room. The margin s < 1 keeps (1 - s) tau_lim for what the decentralised model
misses (the other joints' steps coupling in). A joint whose static torque alone is past
s tau_lim would then be forbidden every change that loads it more, deceleration
included: moving with its load (a joint 2 folding under a payload), it could never
slow down, and it runs on into the static bound (seen in the campaign: joint 2 pinned
at 0.15 rad/s from 0.88 to 0.95 tau_lim, then a jump of the other joints saturated
it). Such a joint's box uses half of its remaining room to the real limit instead,

    |tau_s,i + K_v,i (dq_i - dq_prev,i)| <= |tau_s,i| + (tau_lim,i - |tau_s,i|) / 2,

so it can always brake, gently (at s = 1 nothing changes).
"""

from __future__ import annotations

import numpy as np

from wmm_qp.control.constraints.limit import VelocityLimit

N_BASE = 3


class AccelerationTorqueLimit(VelocityLimit):
    """Bound on tau_s,i + K_v,i (dq_i - dq_prev,i) on the seven arm joints (14 rows)."""

    def __init__(self, robot, margin: float = 1.0, time_constant_s: float = 0.011) -> None:
        if not 0 < margin <= 1:
            raise ValueError(f"margin must be in (0, 1], got {margin!r}")
        if not (np.isfinite(time_constant_s) and time_constant_s > 0):
            raise ValueError(f"time_constant_s must be positive, got {time_constant_s!r}")
        self.margin = float(margin)
        self.time_constant_s = float(time_constant_s)
        self.tau_max_nm = self.margin * np.asarray(robot.params.tau_lim_nm, dtype=float)
        self._names = list(robot.params.arm_joints)
        n_arm = len(self._names)
        self.k_v = np.diag(robot.mass_matrix(robot.q0[N_BASE:])) / self.time_constant_s
        self._G = np.zeros((2 * n_arm, robot.nq))
        self._h = np.zeros(2 * n_arm)
        self._tau_lim_nm = np.asarray(robot.params.tau_lim_nm, dtype=float)
        self._lo_inf = np.full(robot.nq, -np.inf)
        self._hi_inf = np.full(robot.nq, np.inf)

    def row_names(self) -> list[str]:
        return [f"{n}_accel_torque_upper" for n in self._names] + [
            f"{n}_accel_torque_lower" for n in self._names
        ]

    def compute_box(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        """The same bound as a box on the arm entries of dq (K_v is diagonal):
        dq_prev,i + (-s tau_lim - tau_s,i) / K_v,i <= dq_i <= dq_prev,i + (s tau_lim -
        tau_s,i) / K_v,i; the base entries are +-inf. Before softening (lo may exceed 0)."""
        n_base = configuration.dq_prev.shape[0] - len(self._names)
        lo, hi = self._lo_inf.copy(), self._hi_inf.copy()  # np.full's values, cheaper
        prev = configuration.dq_prev[n_base:]
        tau = configuration.tau_s_nm
        tau_max = self._room_nm(tau)
        lo[n_base:] = prev + (-tau_max - tau) / self.k_v
        hi[n_base:] = prev + (tau_max - tau) / self.k_v
        return lo, hi

    def _room_nm(self, tau: np.ndarray) -> np.ndarray:
        """Per joint: s tau_lim, or past it the braking room (module docstring)."""
        tau_max = self.tau_max_nm
        if self.margin < 1.0:
            a = np.abs(tau)
            over = a >= tau_max
            if over.any():
                tau_max = np.where(over, a + 0.5 * np.maximum(self._tau_lim_nm - a, 0.0), tau_max)
        return tau_max

    def compute_rows(self, configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(G, h) before softening; ``configuration.dq_prev`` is the previous command."""
        n = len(self._names)
        k = self.k_v
        tau = configuration.tau_s_nm
        k_prev = k * configuration.dq_prev[N_BASE:]
        idx = np.arange(n)
        self._G[idx, N_BASE + idx] = k
        self._G[n + idx, N_BASE + idx] = -k
        tau_max = self._room_nm(tau)
        self._h[:n] = tau_max - tau + k_prev
        self._h[n:] = tau_max + tau - k_prev
        return self._G, self._h
