"""Wheel speed limits |u_b,i| <= w_max on the mecanum wheels (mink has none)."""

from __future__ import annotations

import numpy as np

from wmm_qp.control.constraints.limit import VelocityLimit

N_BASE = 3
WHEELS = ("w_fl", "w_fr", "w_bl", "w_br")


class WheelSpeedLimit(VelocityLimit):
    """u_b = J_B^+ J_I(theta_b)^T dq_b (the wheel speeds realising dq_b, eq. 31), and

        -w_max <= u_b <= w_max  (rad/s, robot.params.wheel_speed_max_rad_s),

    as 8 rows on dq: [B 0; -B 0] dq <= w_max with B = J_B^+ J_I^T (4x3).
    """

    def __init__(self, robot, scale: float = 1.0) -> None:
        if not 0 < scale <= 1:
            raise ValueError(f"scale must be in (0, 1], got {scale!r}")
        self.base = robot.base
        self._robot = robot
        self.w_max = scale * float(robot.params.wheel_speed_max_rad_s)
        self._J_B_pinv = np.linalg.pinv(robot.base.J_B)
        self._G = np.zeros((8, robot.nq))
        self._h = np.full(8, self.w_max)

    def row_names(self) -> list[str]:
        return [f"{w}_speed_upper" for w in WHEELS] + [f"{w}_speed_lower" for w in WHEELS]

    def wheel_matrix(self, theta_b: float) -> np.ndarray:
        """B (4x3): u_b = B dq_b."""
        return self._J_B_pinv @ self.base.J_I(theta_b).T

    def compute_rows(self, configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        B = self._robot.wheel_matrix(float(configuration.q_now[2]))  # kept per heading
        self._G[:4, :N_BASE] = B
        self._G[4:, :N_BASE] = -B
        return self._G, self._h
