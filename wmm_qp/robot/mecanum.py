"""Kinematics of the 4-wheel mecanum base (paper eq. 31).

Wheel order is u_b = [w_fl, w_fr, w_bl, w_br] (rad/s); base coordinates are
q_b = [x_b, y_b, theta_b] in the world frame (m, m, rad).
"""

from __future__ import annotations

import math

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
        # the matrices of the last heading asked for: a control tick and a physics step
        # ask for one heading several times (the returned arrays must not be modified)
        self._theta: float | None = None
        self._J_I = self._P = self._B = None

    @staticmethod
    def J_I(theta_b: float) -> np.ndarray:
        """Rotation from the base frame to the world frame (3x3, planar + yaw)."""
        c, s = math.cos(theta_b), math.sin(theta_b)  # a scalar: math's, not numpy's ufunc
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def _at(self, theta_b: float) -> None:
        theta_b = float(theta_b)
        if theta_b != self._theta:
            rot = self.J_I(theta_b)
            self._theta, self._J_I = theta_b, rot
            self._P = self._B = None  # each on demand: the plant asks for P, a controller B

    def P(self, theta_b: float) -> np.ndarray:
        """The base constraint matrix P(q_b) = J_I(theta_b) J_B (3x4): dq_b = P u_b."""
        self._at(theta_b)
        if self._P is None:
            self._P = self._J_I @ self.J_B
        return self._P

    def wheel_matrix(self, theta_b: float) -> np.ndarray:
        """B (4x3) = J_B^+ J_I(theta_b)^T: the wheel speeds u_b = B dq_b."""
        self._at(theta_b)
        if self._B is None:
            self._B = self._J_B_pinv @ self._J_I.T
        return self._B

    def base_velocity(self, u_b_rad_s: np.ndarray, theta_b: float) -> np.ndarray:
        """World-frame base velocity [dx (m/s), dy (m/s), dtheta (rad/s)] from wheel speeds."""
        return self.P(theta_b) @ u_b_rad_s

    def wheel_speeds(self, dq_b_world: np.ndarray, theta_b: float) -> np.ndarray:
        """The wheel speeds (rad/s) that realise a world-frame base velocity exactly."""
        self._at(theta_b)
        return self._J_B_pinv @ (self._J_I.T @ dq_b_world)
