"""Weighted QP: one problem, the same tasks with weights (mink's way).

    min  w ||J dq - dx_r||^2 + (dq - dq_N)^T W (dq - dq_N)   s.t. bounds
    (w = wqp_task_weight; W the joint-velocity weight, identity by default)

(plus w_h ||A dq - b||^2, the torque-headroom task, on ticks where it has rows;
w_h = wqp_headroom_weight.)

With no bound active the minimiser is (w J^T J + I)^-1 (w J^T dx_r + dq_N): it tends
to eq. 2 as w grows; its end-effector error is J dq - dx_r = -(I + w J J^T)^-1 (dx_r -
J dq_N), of order 1/(w sigma_min^2) relative (sigma_min: J's smallest singular value).
With w = 1e4 that is about 1e-4..1e-3 here: the strict hqp has no such error.
"""

from __future__ import annotations

import numpy as np

from wmm_qp.control.controllers.qp_base import QpController
from wmm_qp.control.objectives import TorqueHeadroomTask
from wmm_qp.control.qp import HardConstraints, QpProblem


class WqpController(QpController):
    kind = "wqp"

    def __init__(self, cfg, feae, robot, dt_s: float) -> None:
        super().__init__(cfg, feae, robot, dt_s)
        self.headroom_task = (
            TorqueHeadroomTask(robot, cfg.headroom_margin, cfg.headroom_horizon_s, cfg.rated_load_n)
            if cfg.headroom_task
            else None
        )
        # diag(W + regularisation) of the Hessian: both fixed, built once
        self._P_diag = np.diag(self.joint_weight + cfg.regularisation)

    def _levels(self, dx_r: np.ndarray, hard: HardConstraints) -> tuple[np.ndarray, bool]:
        c = self.configuration
        w = self.cfg.wqp_task_weight
        W = self.joint_weight
        P = w * (c.J.T @ c.J) + self._P_diag
        q = -(w * (c.J.T @ dx_r) + W * c.dq_n)
        if self.headroom_task is not None:
            A, b = self.headroom_task.rows(c)
            if A.shape[0]:
                w_h = self.cfg.wqp_headroom_weight
                P = P + w_h * (A.T @ A)
                q = q - w_h * (A.T @ b)
        problem = QpProblem(P, q, hard.G, hard.h, None, None, hard.lb, hard.ub)
        return self.backend.solve(problem, slot="wqp"), True
