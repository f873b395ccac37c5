"""The baseline: eq. 2, dq = J+ dx_r + (I - J+ J) dq_N, with dq_N from eq. 30.

With joint-velocity weights other than 1 (the stack's FEAE objective's: ``[stack.feae]
arm_velocity_weight``, ``base_yaw_weight``) the pseudoinverse is the weighted one,
J+_W = W^-1 J^T (J W^-1 J^T)^-1, W = diag(1, 1, w_yaw, w, ..., w): the minimiser of
(dq - dq_N)^T W (dq - dq_N) subject to J dq = dx_r, as in the stack's FEAE objective.
"""

from __future__ import annotations

import numpy as np

from wmm_qp.control.controller import Controller
from wmm_qp.control.feae import Feae, FeaeSchedule
from wmm_qp.control.objectives.feae import FeaeVelocity, feae_at
from wmm_qp.control.solve import StackSolution, norm
from wmm_qp.status import BOUNDS_VIOLATED, OK


class PinvController(Controller):
    """The paper's pseudoinverse law, unchanged: no bound is enforced. A command that
    breaks one is sent as it is, with status ``bounds_violated`` and the broken bounds
    named in ``active_bounds`` (counted, never silent). The stack's levels are not
    solved (eq. 2 is fixed: the end effector first, FEAE in its null space); its
    constraints are what the command is checked against."""

    kind = "pinv"

    def __init__(
        self, cfg, feae, robot, dt_s: float, stack=None, backend=None, obstacles=()
    ) -> None:
        super().__init__(cfg, feae, robot, dt_s, stack, obstacles)
        feae_objectives = self.stack.find(FeaeVelocity)
        # eq. 2's dq_N whatever the stack holds: the [feae] options' own where it has no
        # FEAE objective
        self._own_feae = self.feae is None
        if self._own_feae:
            self.feae = FeaeSchedule(Feae(robot, feae))
        # W is the FEAE objective's (none in the stack: eq. 2's unweighted J+)
        self.joint_weight = (
            feae_objectives[0].joint_weights if feae_objectives else np.ones(robot.nq)
        )
        self._weighted = not (self.joint_weight == 1.0).all()

    def _needs_load_rate(self) -> bool:
        return self.stack.constraints_need_load_rate  # no objective is solved

    def _observe(self, configuration, dq) -> None:
        super()._observe(configuration, dq)
        if self._own_feae:
            self.feae.observe(dq, self.dt_s)

    def reset(self, dq_prev=None) -> None:
        super().reset(dq_prev)
        if self._own_feae:
            self.feae.reset()

    def _solve(self, configuration) -> StackSolution:
        bounds = self.stack.bounds(configuration, self.dt_s)
        J, dq_n = configuration.J, feae_at(configuration, self.feae)[1]
        if not self._weighted:
            J_pinv = np.linalg.pinv(J)
        else:
            JWi = J / self.joint_weight  # J W^-1
            J_pinv = JWi.T @ np.linalg.pinv(JWi @ J.T)
        dx_r = self.dx_r_world
        dq = J_pinv @ (dx_r - J @ dq_n) + dq_n  # = J+ dx_r + (I - J+ J) dq_N
        broken = bounds.broken(dq)
        status = BOUNDS_VIOLATED if broken else OK
        return StackSolution(dq, status, bounds, active=broken, residual=norm(J @ dq - dx_r))
