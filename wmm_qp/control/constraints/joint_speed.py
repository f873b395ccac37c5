"""Arm joint speed limits |dq_i| <= dq_max_i (rad/s, Gen3: robot.params.dq_max_rad_s)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.control.stack.constraint import Names
from wmm_qp.control.stack.fixed_shape import FixedShapeConstraint
from wmm_qp.options import option


class JointSpeedLimit(FixedShapeConstraint):
    """-s dq_max <= dq_m <= s dq_max on the seven arm joints (s = ``scale``); the base is
    left to the wheels."""

    has_box = True

    @dataclass(frozen=True)
    class Options:
        scale: float = option(1.0, "fraction of the robot's joint speed limits", lo=1e-6, hi=1.0)

    def __init__(self, robot, scale: float = 1.0) -> None:
        super().__init__(robot.nq)
        if not 0 < scale <= 1:
            raise ValueError(f"scale must be in (0, 1], got {scale!r}")
        self._ub = np.full(robot.nq, np.inf)
        self._ub[robot.n_base :] = scale * np.asarray(robot.params.dq_max_rad_s, dtype=float)
        self._lb = -self._ub
        self._names = tuple(f"{n}_speed" for n in robot.joint_names)

    def names(self) -> Names:
        return Names(box=self._names)

    def write(self, state, lb, ub, G, h) -> None:
        lb[:] = self._lb
        ub[:] = self._ub
