"""Strict (lexicographic) QP: the end-effector task first, FEAE second, hard bounds on both.

    level 1:  min ||J dq - dx_r||^2                      s.t. bounds
    level 2:  min (dq - dq_N)^T W (dq - dq_N)  s.t. J dq = J dq_1*,  bounds
              (W = diag(1, 1, 1, arm_velocity_weight, ...), identity by default)

On ticks where a joint's predicted torque is past its headroom margin, the torque-
headroom task (tasks_qp/torque_headroom.py) A dq = b joins level 2 as its main term,
damped by FEAE's (mu = ``headroom_damping``):

    level 2': min ||A dq - b||^2 + mu (dq - dq_N)^T W (dq - dq_N)  s.t. J dq = J dq_1*, bounds

Why damped: b often cannot be reached within the bounds (the load grows faster than the
acceleration-torque box lets the arm fold). An undamped level then maximises A dq over
the bounds' polytope: a vertex, where every joint with any leverage on the torque,
however small (joint 1 and 3, the base's yaw), runs at its bound, and the end-effector
task's null space turns that into a base spin. mu makes a joint move in proportion to its
leverage (damped least squares), and the levels below have nothing left to decide: the
damped level's minimiser is also FEAE's under its optimum, so it is the last level.
With ``headroom_damping = 0`` the task is an undamped level of its own between the two.

(plus ``regularisation`` ||dq||^2 on each level). With no bound active and J of full
row rank, level 1 gives J dq = dx_r and level 2 is the least-distance problem whose
minimiser is eq. 2, dq = J+ dx_r + (I - J+ J) dq_N, exactly (test_controllers.py).
The backend solves the two levels in sequence (one QP each, warm-started per level by
``proxsuite-warm``) or, for ``daqp-hier``, in one prioritised call.
"""

from __future__ import annotations

import numpy as np

from wmm_qp.control.controllers.qp_base import QpController
from wmm_qp.control.objectives import EndEffectorVelocityTask, FeaeTask, TorqueHeadroomTask
from wmm_qp.control.qp import HardConstraints, LeastSquaresLevel
from wmm_qp.errors import SolverError


class HqpController(QpController):
    kind = "hqp"

    def __init__(self, cfg, feae, robot, dt_s: float) -> None:
        super().__init__(cfg, feae, robot, dt_s)
        self.ee_task = EndEffectorVelocityTask(dt_s)
        self.feae_task = FeaeTask(robot.nq, dt_s, joint_weight=self.joint_weight)
        self.headroom_task = (
            TorqueHeadroomTask(robot, cfg.headroom_margin, cfg.headroom_horizon_s, cfg.rated_load_n)
            if cfg.headroom_task
            else None
        )
        self._level1_solution: np.ndarray | None = None
        self._damped_feae_A: tuple | None = None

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
        levels = [level1, level2]
        if self.headroom_task is not None:
            A, b = self.headroom_task.rows(c)
            if A.shape[0]:
                levels[1:] = self._headroom_levels(A, b, level2)
        reg = self.cfg.regularisation
        self._level1_solution = None
        try:
            solutions = self.backend.solve_hierarchy(levels, hard, reg)
        except SolverError:
            # level 2 may fail alone: send level 1's optimum (status secondary_failed)
            return self.backend.solve_hierarchy([level1], hard, reg)[-1], False
        # where level 1 is held at a vertex of the bounds (the end-effector task cannot
        # be met), level 2's feasible set is that point and its solve may end inexact
        self._level1_solution = solutions[0]
        return solutions[-1], True

    def _alternative(self) -> np.ndarray | None:
        return self._level1_solution

    def _headroom_levels(self, A, b, feae_level) -> list[LeastSquaresLevel]:
        mu = self.cfg.headroom_damping
        if mu == 0.0:
            return [LeastSquaresLevel(A, b, "torque_headroom"), feae_level]
        s = np.sqrt(mu)
        if self._damped_feae_A is None or self._damped_feae_A[0] is not feae_level.A:
            # s * sqrt(W): the FEAE task's fixed Jacobian, scaled once
            self._damped_feae_A = (feae_level.A, s * feae_level.A)
        A2 = np.vstack([A, self._damped_feae_A[1]])
        b2 = np.concatenate([b, s * feae_level.b])
        return [LeastSquaresLevel(A2, b2, "torque_headroom+feae")]
