"""The primary objective: the end effector follows the reference twist dx_r."""

from __future__ import annotations

import numpy as np

from wmm_qp.control.stack.objective import Objective


class EndEffectorVelocity(Objective):
    """J(q) dq = dx_r: rows (J, dx_r), 6 of them.

    dx_r = [v; w] (m/s, rad/s) is the world-frame twist at the end effector of eq. 3
    (:mod:`wmm_qp.control.reference`), the admittance's output; the state carries it
    (``state.dx_r_world``)."""

    def __init__(self, robot=None, weight: float = 1.0) -> None:
        super().__init__(weight)

    def rows(self, state) -> tuple[np.ndarray, np.ndarray]:
        return state.J, state.dx_r_world
