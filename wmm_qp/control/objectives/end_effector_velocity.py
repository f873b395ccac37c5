"""The primary objective: the end effector follows the reference twist dx_r."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.control.config import EE_SHARED_LEVEL_WEIGHT
from wmm_qp.control.stack.objective import Objective
from wmm_qp.options import option


class EndEffectorVelocity(Objective):
    """W J(q) dq = W dx_r: rows (W J, W dx_r), 6 of them, W = diag(1, 1, w_z, 1, 1, 1).

    dx_r = [v; w] (m/s, rad/s) is the world-frame twist at the end effector of eq. 3
    (:mod:`wmm_qp.control.reference`), the admittance's output; the state carries it
    (``state.dx_r_world``).

    Its default weight is wqp's, 1e4: in a level it shares (``[["ee_velocity", "feae"]]``)
    the handle's motion then dominates, as the cane's primary task must. At weight 1
    against FEAE's 1 the level traded it away: the handle sank 24 cm in 30 s of a
    push-free stand. In a level of its own the weight changes nothing.

    The vertical row is scaled by ``vertical_weight`` (w_z): where the bounds forbid the
    twist (a base stopped by the surroundings, the arm at its load envelope) the level's
    least squares trades the rows against each other, and the vertical is the axis that
    carries the user: at w_z = 1 the arm bought horizontal progress with height (the
    handle rose 17 mm over a low table while the lead pushed on). Where the twist is met,
    w_z changes nothing."""

    default_weight = EE_SHARED_LEVEL_WEIGHT

    @dataclass(frozen=True)
    class Options:
        vertical_weight: float = option(
            10.0, "scale of the vertical row against the others where the twist cannot be"
            " met", positive=True,
        )  # fmt: skip

    def __init__(
        self, robot=None, weight: float = EE_SHARED_LEVEL_WEIGHT, vertical_weight: float = 10.0
    ) -> None:
        super().__init__(weight)
        if not (np.isfinite(vertical_weight) and vertical_weight > 0):
            raise ValueError(f"vertical_weight must be positive, got {vertical_weight!r}")
        self.vertical_weight = float(vertical_weight)

    def rows(self, state) -> tuple[np.ndarray, np.ndarray]:
        J, b = state.J, state.dx_r_world
        if self.vertical_weight == 1.0:
            return J, b
        A = J.copy()
        A[2] *= self.vertical_weight
        b = b.copy()
        b[2] *= self.vertical_weight
        return A, b
