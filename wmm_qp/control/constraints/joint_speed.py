"""Arm joint speed limits |dq_i| <= dq_max_i (rad/s, Gen3: robot.params.dq_max_rad_s)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.control.stack.constraint import Constraint, Inequalities, Names
from wmm_qp.options import CheckedOptions, option


class JointSpeedLimit(Constraint):
    """-s dq_max <= dq_m <= s dq_max on the seven arm joints (s = ``scale``); the base is
    left to the wheels."""

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        scale: float = option(1.0, "fraction of the robot's joint speed limits", lo=1e-6, hi=1.0)

    def __init__(self, robot, options: Options | None = None) -> None:
        super().__init__(robot.nq)
        self.options = options = options or self.Options()
        scale = options.scale
        self._ub = np.full(robot.nq, np.inf)
        self._ub[robot.n_base :] = scale * np.asarray(robot.params.dq_max_rad_s, dtype=float)
        self._lb = -self._ub
        self._names = tuple(f"{n}_speed" for n in robot.joint_names)

    def names(self) -> Names:
        return Names(box=self._names)

    def compute(self, configuration, dt: float, out: Inequalities | None = None) -> Inequalities:
        out = self.output(out)
        out.lb[:] = self._lb
        out.ub[:] = self._ub
        return out
