"""The primary task: the end effector follows a world-frame twist dx_r (6)."""

from __future__ import annotations

import mink
import numpy as np

from wmm_qp.control.objectives.configuration import WmmConfiguration


class EndEffectorVelocityTask(mink.Task):
    """J(q) dq = dx_r, in mink's displacement form J dq dt = -e with e = -dx_r dt.

    dx_r = [v; w] (m/s, rad/s) in the world frame at the end effector, the output of
    eq. 3 (wmm_qp.control.reference). ``cost`` weights the six rows (mink convention).
    """

    def __init__(self, dt_s: float, cost: float | np.ndarray = 1.0) -> None:
        if not dt_s > 0:
            raise ValueError(f"dt_s must be positive, got {dt_s!r}")
        super().__init__(cost=np.broadcast_to(np.asarray(cost, float), (6,)).copy())
        self.dt_s = float(dt_s)
        self.dx_r = np.zeros(6)

    def set_target_twist(self, dx_r: np.ndarray) -> None:
        self.dx_r = np.asarray(dx_r, dtype=float)

    def compute_error(self, configuration: WmmConfiguration) -> np.ndarray:
        return -self.dx_r * self.dt_s

    def compute_jacobian(self, configuration: WmmConfiguration) -> np.ndarray:
        return configuration.J
