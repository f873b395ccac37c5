"""Wheel acceleration limits: the command's wheel speeds change by at most a_max dt per tick.

The drive motors change a wheel's speed at a_max at most (robot file, ``[base]
wheel_accel_max_rad_s2``; the plant's wheels follow their command at that rate,
plant/mujoco_plant.py). A command further from the previous one than a_max dt is not
what the base does during the tick, and the arm, carried by the base, feels the jump as
an inertial force. So, with u_b = B dq_b (B = J_B^+ J_I(theta_b)^T, 4x3, eq. 31) and
u_prev the previous command's wheel speeds (rad/s):

    u_prev - a_max dt  <=  B dq_b  <=  u_prev + a_max dt,

as 8 rows on dq: [B 0; -B 0] dq <= [u_prev + a_max dt; -(u_prev - a_max dt)].

dq = 0 is outside these rows whenever a wheel turns faster than a_max dt: the controller
widens them to admit a command that every other bound allows (``Controller.bounds``),
so the QP stays feasible; the base then slows at a_max, as the plant does anyway.
"""

from __future__ import annotations

import numpy as np

from wmm_qp.control.constraints.limit import VelocityLimit
from wmm_qp.control.constraints.wheel_speed import WHEELS

N_BASE = 3


class WheelAccelerationLimit(VelocityLimit):
    """|B dq_b - u_prev| <= a_max dt on the four wheels (8 rows).

    Args:
        robot: RobotModel; a_max is ``robot.params.wheel_accel_max_rad_s2`` unless given.
        accel_max_rad_s2: override of a_max (rad/s^2, positive).
    """

    def __init__(self, robot, accel_max_rad_s2: float | None = None) -> None:
        a = robot.params.wheel_accel_max_rad_s2 if accel_max_rad_s2 is None else accel_max_rad_s2
        if not (np.isfinite(a) and a > 0):
            raise ValueError(f"accel_max_rad_s2 must be positive and finite, got {a!r}")
        self.base = robot.base
        self._robot = robot
        self.accel_max_rad_s2 = float(a)
        self._J_B_pinv = np.linalg.pinv(robot.base.J_B)
        self._G = np.zeros((8, robot.nq))
        self._h = np.zeros(8)

    def row_names(self) -> list[str]:
        return [f"{w}_accel_upper" for w in WHEELS] + [f"{w}_accel_lower" for w in WHEELS]

    def wheel_matrix(self, theta_b: float) -> np.ndarray:
        """B (4x3): u_b = B dq_b at heading theta_b."""
        return self._J_B_pinv @ self.base.J_I(theta_b).T

    def compute_rows(self, configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(G, h) before widening; ``configuration.wheel_speed_prev_rad_s`` (4) is the
        previous command's wheel speeds."""
        B = self._robot.wheel_matrix(float(configuration.q_now[2]))  # kept per heading
        step = self.accel_max_rad_s2 * dt
        u_prev = configuration.wheel_speed_prev_rad_s
        self._G[:4, :N_BASE] = B
        self._G[4:, :N_BASE] = -B
        self._h[:4] = u_prev + step
        self._h[4:] = step - u_prev
        return self._G, self._h
