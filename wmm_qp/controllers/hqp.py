"""Strict (lexicographic) QP: the end-effector task first, FEAE second, hard bounds on both.

    level 1:  min ||J dq - dx_r||^2                      s.t. bounds
    (level 1b: the torque-headroom task, tasks_qp/torque_headroom.py, only on ticks
     where a joint's predicted torque is past its headroom margin; J dq = J dq_1* kept)
    level 2:  min (dq - dq_N)^T W (dq - dq_N)  s.t. J dq = J dq_1*,  bounds
              (W = diag(1, 1, 1, arm_velocity_weight, ...), identity by default)

(plus ``regularisation`` ||dq||^2 on each level). With no bound active and J of full
row rank, level 1 gives J dq = dx_r and level 2 is the least-distance problem whose
minimiser is eq. 2, dq = J+ dx_r + (I - J+ J) dq_N, exactly (test_controllers.py).
The backend solves the two levels in sequence (one QP each, warm-started per level by
``proxsuite-warm``) or, for ``daqp-hier``, in one prioritised call.
"""

from __future__ import annotations

import numpy as np

from wmm_qp.controllers.qp_base import QpController
from wmm_qp.errors import SolverError
from wmm_qp.qp import HardConstraints, LeastSquaresLevel
from wmm_qp.tasks_qp import EndEffectorVelocityTask, FeaeTask, TorqueHeadroomTask


class HqpController(QpController):
    kind = "hqp"

    def __init__(self, cfg, feae, robot, dt_s: float) -> None:
        super().__init__(cfg, feae, robot, dt_s)
        self.ee_task = EndEffectorVelocityTask(dt_s)
        self.feae_task = FeaeTask(robot.nq, dt_s, joint_weight=self.joint_weight)
        self.headroom_task = (
            TorqueHeadroomTask(robot, cfg.headroom_margin, cfg.headroom_horizon_s)
            if cfg.headroom_task
            else None
        )

    def _levels(self, dx_r: np.ndarray, hard: HardConstraints) -> tuple[np.ndarray, bool]:
        c, dt = self.configuration, self.dt_s
        self.ee_task.set_target_twist(dx_r)
        # mink tasks speak displacements (J dq dt = -e): back to velocities here
        level1 = LeastSquaresLevel(
            self.ee_task.compute_jacobian(c), -self.ee_task.compute_error(c) / dt, "ee"
        )
        level2 = LeastSquaresLevel(
            self.feae_task.compute_jacobian(c), -self.feae_task.compute_error(c) / dt, "feae"
        )
        levels = [level1]
        if self.headroom_task is not None:
            A, b = self.headroom_task.rows(c)
            if A.shape[0]:
                levels.append(LeastSquaresLevel(A, b, "torque_headroom"))
        levels.append(level2)
        reg = self.cfg.regularisation
        try:
            return self.backend.solve_hierarchy(levels, hard, reg)[-1], True
        except SolverError:
            # level 2 may fail alone: send level 1's optimum (status secondary_failed)
            return self.backend.solve_hierarchy([level1], hard, reg)[-1], False
