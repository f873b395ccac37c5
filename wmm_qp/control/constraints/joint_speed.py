"""Arm joint speed limits |dq_i| <= dq_max_i (rad/s, Gen3: robot.params.dq_max_rad_s)."""

from __future__ import annotations

import numpy as np

from wmm_qp.control.constraints.limit import BoxLimit

N_BASE = 3


class JointSpeedLimit(BoxLimit):
    """-dq_max <= dq_m <= dq_max on the seven arm joints; the base is left to the wheels."""

    def __init__(self, robot, scale: float = 1.0) -> None:
        if not 0 < scale <= 1:
            raise ValueError(f"scale must be in (0, 1], got {scale!r}")
        self._ub = np.full(robot.nq, np.inf)
        self._ub[N_BASE:] = scale * np.asarray(robot.params.dq_max_rad_s, dtype=float)
        self._lb = -self._ub
        self.finite_upper = np.isfinite(self._ub)
        self.finite_lower = np.isfinite(self._lb)
        self._names = list(robot.params.base_joints) + list(robot.params.arm_joints)

    def variable_names(self) -> list[str]:
        return [f"{n}_speed" for n in self._names]

    def compute_bounds(self, configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        return self._lb, self._ub
