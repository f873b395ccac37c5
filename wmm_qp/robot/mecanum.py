"""Kinematics of the 4-wheel mecanum base (paper eq. 31).

Wheel order is u_b = [w_fl, w_fr, w_bl, w_br] (rad/s); base coordinates are
q_b = [x_b, y_b, theta_b] in the world frame (m, m, rad).
"""

from __future__ import annotations

import numpy as np


class MecanumBase:
    """P(q_b) = J_I(theta_b) J_B, with

    J_B = R_w / 4 * [[ 1,  1,  1,  1],
                     [-1,  1,  1, -1],
                     [-k,  k, -k,  k]],   k = 1 / (l1 + l2),

    mapping wheel speeds to the world-frame base velocity dq_b = P(q_b) u_b.
    """

    n_wheels = 4

    def __init__(self, wheel_radius_m: float, l1_m: float, l2_m: float) -> None:
        for name, value in (("wheel_radius_m", wheel_radius_m), ("l1_m", l1_m), ("l2_m", l2_m)):
            if not np.isfinite(value) or value <= 0.0:
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        self.wheel_radius_m = float(wheel_radius_m)
        self.l1_m = float(l1_m)
        self.l2_m = float(l2_m)
        k = 1.0 / (self.l1_m + self.l2_m)
        self.J_B = (self.wheel_radius_m / 4.0) * np.array(
            [[1.0, 1.0, 1.0, 1.0], [-1.0, 1.0, 1.0, -1.0], [-k, k, -k, k]]
        )
        # The rows of J_B are orthogonal, so its pseudoinverse is a scaled transpose.
        self._J_B_pinv = np.linalg.pinv(self.J_B)

    @staticmethod
    def J_I(theta_b: float) -> np.ndarray:
        """Rotation from the base frame to the world frame (3x3, planar + yaw)."""
        c, s = np.cos(theta_b), np.sin(theta_b)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def P(self, theta_b: float) -> np.ndarray:
        """The base constraint matrix P(q_b) (3x4): dq_b = P u_b."""
        return self.J_I(theta_b) @ self.J_B

    def base_velocity(self, u_b_rad_s: np.ndarray, theta_b: float) -> np.ndarray:
        """World-frame base velocity [dx (m/s), dy (m/s), dtheta (rad/s)] from wheel speeds."""
        return self.P(theta_b) @ np.asarray(u_b_rad_s, dtype=float)

    def wheel_speeds(self, dq_b_world: np.ndarray, theta_b: float) -> np.ndarray:
        """The wheel speeds (rad/s) that realise a world-frame base velocity exactly."""
        return self._J_B_pinv @ (self.J_I(theta_b).T @ np.asarray(dq_b_world, dtype=float))
