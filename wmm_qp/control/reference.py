"""The closed-loop end-effector reference (paper eq. 3) with an orientation hold.

dx_r = [v_r; w_r] (6, world frame, m/s and rad/s):

- v_r = dx_d + K_x (x_d - x)                 (eq. 3; x, x_d in m, world frame)
- w_r = w_d + K_rot log(R_d R^T)             (a P hold of the orientation R_d, sec. 4.1)

log(R_d R^T) is the world-frame rotation vector taking R to R_d: with dR/dt = [w]x R
and w = K_rot log(R_d R^T) the orientation error decays at the rate K_rot.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


class EndEffectorReference:
    """eq. 3 for the position, an orientation hold of R_d (by default the initial one).

    Args:
        robot: the controller's RobotModel.
        K_x: position gain (1/s).
        K_rot: orientation gain (1/s).
    """

    def __init__(self, robot, K_x: float, K_rot: float) -> None:
        if not (np.isfinite(K_x) and K_x >= 0 and np.isfinite(K_rot) and K_rot >= 0):
            raise ValueError(f"gains must be finite and >= 0, got K_x={K_x}, K_rot={K_rot}")
        self.robot = robot
        self.K_x = float(K_x)
        self.K_rot = float(K_rot)
        self.x_d_m: np.ndarray | None = None
        self.R_d: np.ndarray | None = None
        self._twist = np.zeros(6)

    def reset(self, q: np.ndarray) -> None:
        """Hold the end-effector pose at q: x_d = x(q), R_d = R(q)."""
        self.x_d_m, self.R_d = self.robot.fk(q)

    def twist(
        self,
        q: np.ndarray,
        x_d_m: np.ndarray | None = None,
        dx_d_m_s: np.ndarray | None = None,
        R_d: np.ndarray | None = None,
    ) -> np.ndarray:
        """dx_r (6, world [v; w]) at q for the desired position x_d, velocity dx_d and
        orientation R_d.

        Missing x_d / dx_d / R_d mean the held position, zero velocity and the held
        orientation. The first call without a prior ``reset`` holds the pose at q.
        """
        if self.x_d_m is None:
            self.reset(q)
        x, rot = self.robot.fk(q)
        target = self.x_d_m if x_d_m is None else np.asarray(x_d_m, dtype=float)
        out = self._twist
        out[:3] = self.K_x * (target - x)
        if dx_d_m_s is not None:
            out[:3] += dx_d_m_s
        out[3:] = self.K_rot * pin.log3((self.R_d if R_d is None else R_d) @ rot.T)
        return out.copy()
