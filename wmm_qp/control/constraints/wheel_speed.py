"""Wheel speed limits |u_b,i| <= w_max on the mecanum wheels (mink has none)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.compiled import F8, M, V, kernel
from wmm_qp.control.stack.constraint import Names
from wmm_qp.control.stack.fixed_shape import FixedShapeConstraint
from wmm_qp.options import option

WHEELS = ("w_fl", "w_fr", "w_bl", "w_br")


class WheelSpeedLimit(FixedShapeConstraint):
    """u_b = B dq_b, B = J_B^+ J_I(theta_b)^T (4x3: the wheel speeds realising dq_b, eq. 31),

        -s w_max <= u_b <= s w_max  (rad/s, robot.params.wheel_speed_max_rad_s, s = scale),

    as 8 rows on dq: [B 0; -B 0] dq <= s w_max.
    """

    @dataclass(frozen=True)
    class Options:
        scale: float = option(1.0, "fraction of the robot's wheel speed limit", lo=1e-6, hi=1.0)

    def __init__(self, robot, scale: float = 1.0) -> None:
        super().__init__(robot.nq, 8)
        if not 0 < scale <= 1:
            raise ValueError(f"scale must be in (0, 1], got {scale!r}")
        self.n_base = robot.n_base
        self.w_max = scale * float(robot.params.wheel_speed_max_rad_s)
        self._no_shift = np.zeros(4)

    def names(self) -> Names:
        return Names(rows=tuple(f"{w}_speed_{s}" for s in ("upper", "lower") for w in WHEELS))

    def write(self, state, lb, ub, G, h) -> None:
        wheel_rows(state.wheel_matrix, self.w_max, self._no_shift, G, h)


@kernel((M, F8, V, M, V))
def wheel_rows(B, room, shift, G, h):  # pragma: no cover - compiled
    """The rows [B 0; -B 0] dq <= [room + shift; room - shift] into G (8 x nq, the arm
    columns left at zero) and h, for the wheel matrix B (4 x n_base)."""
    n, nb = B.shape
    for i in range(n):
        for k in range(nb):
            G[i, k] = B[i, k]
            G[n + i, k] = -B[i, k]
        h[i] = room + shift[i]
        h[n + i] = room - shift[i]
