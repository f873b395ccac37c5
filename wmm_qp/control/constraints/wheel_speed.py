"""Wheel speed limits |u_b,i| <= w_max on the mecanum wheels (mink has none)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.control.stack.constraint import Constraint, Inequalities, Names
from wmm_qp.options import option

WHEELS = ("w_fl", "w_fr", "w_bl", "w_br")


class WheelSpeedLimit(Constraint):
    """u_b = B dq_b, B = J_B^+ J_I(theta_b)^T (4x3: the wheel speeds realising dq_b, eq. 31),

        -s w_max <= u_b <= s w_max  (rad/s, robot.params.wheel_speed_max_rad_s, s = scale),

    as 8 rows on dq: [B 0; -B 0] dq <= s w_max.
    """

    @dataclass(frozen=True)
    class Options:
        scale: float = option(1.0, "fraction of the robot's wheel speed limit", lo=1e-6, hi=1.0)

    def __init__(self, robot, scale: float = 1.0) -> None:
        super().__init__()
        if not 0 < scale <= 1:
            raise ValueError(f"scale must be in (0, 1], got {scale!r}")
        self.n_base = robot.n_base
        self.w_max = scale * float(robot.params.wheel_speed_max_rad_s)
        self._G = np.zeros((8, robot.nq))
        self._h = np.full(8, self.w_max)

    def names(self) -> Names:
        return Names(rows=tuple(f"{w}_speed_{s}" for s in ("upper", "lower") for w in WHEELS))

    def compute(self, state) -> Inequalities:
        B = state.wheel_matrix
        self._G[:4, : self.n_base] = B
        self._G[4:, : self.n_base] = -B
        return Inequalities(G=self._G, h=self._h)
