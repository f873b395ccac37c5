"""Wheel acceleration limits: the command's wheel speeds change by at most a_max dt per tick.

The drive motors change a wheel's speed at a_max at most (robot file, ``[base]
wheel_accel_max_rad_s2``; the plant's wheels follow their command at that rate,
sim/mujoco_plant.py). A command further from the previous one than a_max dt is not
what the base does during the tick, and the arm, carried by the base, feels the jump as
an inertial force. So, with u_b = B dq_b (B = J_B^+ J_I(theta_b)^T, 4x3, eq. 31) and
u_prev the previous command's wheel speeds (rad/s):

    u_prev - a_max dt  <=  B dq_b  <=  u_prev + a_max dt,

as 8 rows on dq: [B 0; -B 0] dq <= [u_prev + a_max dt; -(u_prev - a_max dt)].

dq = 0 is outside these rows whenever a wheel turns faster than a_max dt: the stack
widens them to admit the reachable previous command (softening ``ADMIT_PREVIOUS``), so
the QP stays feasible; the base then slows at a_max, as the plant does anyway.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.control.constraints.wheel_speed import WHEELS, wheel_rows
from wmm_qp.control.stack.constraint import ADMIT_PREVIOUS, Constraint, Inequalities, Names
from wmm_qp.options import CheckedOptions, option


class WheelAccelerationLimit(Constraint):
    """|B dq_b - u_prev| <= a_max dt on the four wheels (8 rows).

    Args:
        robot: RobotModel; a_max is ``robot.params.wheel_accel_max_rad_s2`` unless given.
        accel_max_rad_s2: override of a_max (rad/s^2, positive; 0 = the robot's).
    """

    softening = ADMIT_PREVIOUS

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        accel_max_rad_s2: float = option(
            0.0, "wheel acceleration limit; 0 = the robot file's wheel_accel_max_rad_s2",
            unit="rad/s^2", nonnegative=True,
        )  # fmt: skip

    def __init__(self, robot, options: Options | None = None) -> None:
        super().__init__(robot.nq)
        self.options = options = options or self.Options()
        a = options.accel_max_rad_s2 or robot.params.wheel_accel_max_rad_s2
        if not (np.isfinite(a) and a > 0):
            raise ValueError(f"accel_max_rad_s2 must be positive and finite, got {a!r}")
        self.n_base = robot.n_base
        self.accel_max_rad_s2 = float(a)

    def names(self) -> Names:
        return Names(rows=tuple(f"{w}_accel_{s}" for s in ("upper", "lower") for w in WHEELS))

    def compute(self, configuration, dt: float, out: Inequalities | None = None) -> Inequalities:
        out = self.output(out)
        step = self.accel_max_rad_s2 * dt
        wheel_rows(configuration.wheel_matrix, step, configuration.wheel_speed_rad_s, out.G, out.h)
        return out
