"""Joint acceleration limits: each arm joint's command changes by at most ddq_max dt per tick.

The Gen3's actuators accelerate at ddq_max at most (robot file, ``[arm] ddq_max_rad_s2``,
Kinova's published limits). A command further from the previous one than ddq_max dt is
a step the servo cannot follow: its velocity error K_d (dq - dq_meas) becomes torque at
once, and at a torque bound that step is what saturates the joint (a strict level whose
optimum switches to a new active set asks it in one tick). So, on the arm entries,

    dq_prev,i - ddq_max,i dt  <=  dq_i  <=  dq_prev,i + ddq_max,i dt,

the base entries free (the wheels have their own, constraints/wheel_acceleration.py). A
new optimum is then reached over several ticks, within these rows, in every level, the
recovery level and the braking command included.

dq = 0 lies outside this box while a joint moves faster than ddq_max dt: the stack widens
it to admit the reachable previous command (softening ``ADMIT_PREVIOUS``), and braking
slows each joint at ddq_max. A previous command beyond the joint's speed limit dq_max (a
controller that knows no bounds, eq. 2 near a singularity) is one the joint never
followed: the box is then about dq_max, the fastest the joint can have been moving.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.compiled import F8, I8, V, kernel
from wmm_qp.control.stack.constraint import ADMIT_PREVIOUS, Constraint, Inequalities, Names
from wmm_qp.options import CheckedOptions, option


class JointAccelerationLimit(Constraint):
    """|dq_i - c_i| <= s ddq_max,i dt on the seven arm joints, as a box (c = dq_prev
    clipped to the speed limits).

    Args:
        robot: RobotModel; ddq_max is ``robot.params.ddq_max_rad_s2``.
        scale: s, the fraction of ddq_max used (0 < s <= 1).
    """

    softening = ADMIT_PREVIOUS
    actuator_limit = True

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        scale: float = option(
            1.0, "joint acceleration bound as a fraction of the robot file's ddq_max_rad_s2",
            lo=1e-6, hi=1.0,
        )  # fmt: skip

    def __init__(self, robot, options: Options | None = None) -> None:
        super().__init__(robot.nq)
        self.options = options = options or self.Options()
        scale = options.scale
        self.n_base = robot.n_base
        self.ddq_max_rad_s2 = float(scale) * np.asarray(robot.params.ddq_max_rad_s2, float)
        self.dq_max_rad_s = np.asarray(robot.params.dq_max_rad_s, float)
        self._names = tuple(f"{n}_accel" for n in robot.joint_names)

    def names(self) -> Names:
        return Names(box=self._names)

    def compute(self, configuration, dt: float, out: Inequalities | None = None) -> Inequalities:
        out = self.output(out)
        _box(configuration.dq, self.ddq_max_rad_s2, self.dq_max_rad_s, dt, self.n_base, out.lb,
             out.ub)  # fmt: skip
        return out


@kernel((V, V, V, F8, I8, V, V))
def _box(dq_prev, ddq_max, dq_max, dt, nb, lo, hi):  # pragma: no cover - compiled
    """lo = c - ddq_max dt, hi = c + ddq_max dt on the arm, c = dq_prev clipped to
    +-dq_max; the base free."""
    for i in range(nb):
        lo[i], hi[i] = -np.inf, np.inf
    for i in range(ddq_max.shape[0]):
        step = ddq_max[i] * dt
        c = min(max(dq_prev[nb + i], -dq_max[i]), dq_max[i])
        lo[nb + i] = c - step
        hi[nb + i] = c + step
