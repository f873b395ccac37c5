"""Wheel speed limits |u_b,i| <= w_max on the mecanum wheels (mink has none)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.compiled import F8, M, V, kernel
from wmm_qp.control.stack.constraint import Constraint, Inequalities, Names
from wmm_qp.options import CheckedOptions, option

WHEELS = ("w_fl", "w_fr", "w_bl", "w_br")


class WheelSpeedLimit(Constraint):
    """u_b = B dq_b, B = J_B^+ J_I(theta_b)^T (4x3: the wheel speeds realising dq_b, eq. 31),

        -s w_max <= u_b <= s w_max  (rad/s, robot.params.wheel_speed_max_rad_s, s = scale),

    as 8 rows on dq: [B 0; -B 0] dq <= s w_max.
    """

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        scale: float = option(1.0, "fraction of the robot's wheel speed limit", lo=1e-6, hi=1.0)

    def __init__(self, robot, options: Options | None = None) -> None:
        super().__init__(robot.nq)
        self.options = options = options or self.Options()
        scale = options.scale
        self.n_base = robot.n_base
        self.w_max = scale * float(robot.params.wheel_speed_max_rad_s)
        self._no_shift = np.zeros(4)

    def names(self) -> Names:
        return Names(rows=tuple(f"{w}_speed_{s}" for s in ("upper", "lower") for w in WHEELS))

    def compute(self, configuration, dt: float, out: Inequalities | None = None) -> Inequalities:
        out = self.output(out)
        wheel_rows(configuration.wheel_matrix, self.w_max, self._no_shift, out.G, out.h)
        return out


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
