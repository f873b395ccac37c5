"""FEAE gradient ascent plus regularisation: ||dq - dq_N||^2_W.

Expanded, (dq - dq_N)^T W (dq - dq_N) = dq^T W dq - 2 dq_N^T W dq + const: the linear
term climbs H (dq_N = k_N [0; grad H], eq. 30) and the quadratic term is the least-norm
regularisation. Below the end-effector objective in a strict stack, with W = I, the
minimiser is eq. 2: dq = J+ dx_r + (I - J+ J) dq_N. With FEAE off (dq_N = 0) it is the
plain least-norm level.
"""

from __future__ import annotations

import numpy as np

from wmm_qp.control.stack.objective import Objective


class FeaeVelocity(Objective):
    """sqrt(W) dq = sqrt(W) dq_N (10 rows). W = diag(1, 1, 1, w, ..., w) weighs the arm's
    joint velocities against the base's (w = [controller] ``arm_velocity_weight``; 1 is
    eq. 2); dq_N is the state's (``state.dq_n``, computed by the controller's FEAE)."""

    def __init__(self, robot, arm_velocity_weight: float = 1.0, weight: float = 1.0) -> None:
        super().__init__(weight)
        if not (np.isfinite(arm_velocity_weight) and arm_velocity_weight > 0):
            raise ValueError(f"arm_velocity_weight must be positive, got {arm_velocity_weight!r}")
        w = np.ones(robot.nq)
        w[robot.n_base :] = arm_velocity_weight
        self._sqrt_w = np.sqrt(w)
        self._A = np.diag(self._sqrt_w)

    @classmethod
    def from_params(cls, ctx, weight: float = 1.0, **params) -> FeaeVelocity:
        return cls(ctx.robot, ctx.controller.arm_velocity_weight, weight=weight)

    def rows(self, state) -> tuple[np.ndarray, np.ndarray]:
        return self._A, self._sqrt_w * state.dq_n
