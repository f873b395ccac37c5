"""The primary objective: the end effector follows the reference twist dx_r."""

from __future__ import annotations

import numpy as np

from wmm_qp.control.config import EE_SHARED_LEVEL_WEIGHT
from wmm_qp.control.stack.objective import Objective


class EndEffectorVelocity(Objective):
    """J(q) dq = dx_r: rows (J, dx_r), 6 of them.

    dx_r = [v; w] (m/s, rad/s) is the world-frame twist at the end effector of eq. 3
    (:mod:`wmm_qp.control.reference`), the admittance's output; the state carries it
    (``state.dx_r_world``).

    Its default weight is wqp's, 1e4: in a level it shares (``[["ee_velocity", "feae"]]``)
    the handle's motion then dominates, as the cane's primary task must. At weight 1
    against FEAE's 1 the level traded it away: the handle sank 24 cm in 30 s of a
    push-free stand. In a level of its own the weight changes nothing."""

    default_weight = EE_SHARED_LEVEL_WEIGHT

    def __init__(self, robot=None, weight: float = EE_SHARED_LEVEL_WEIGHT) -> None:
        super().__init__(weight)

    def rows(self, state) -> tuple[np.ndarray, np.ndarray]:
        return state.J, state.dx_r_world
