"""The stack controllers: ``hqp`` solves the stack strictly (lexicographically), ``wqp``
a one-level stack as one weighted QP; each tick is :func:`wmm_qp.control.solve.solve_stack`
on the controller's configuration, with the backend it keeps (its warm starts).

``wqp``, the default one-level stack (mink's way):

    min  w ||J dq - dx_r||^2 + w_h ||A_h dq - b_h||^2 + (dq - dq_N)^T W (dq - dq_N)

(w = ``[stack.ee_velocity] weight``, 1e4; w_h = ``[stack.torque_headroom] weight``, 100).
With no bound active its minimiser is (w J^T J + W)^-1 (w J^T dx_r + W dq_N): it tends
to eq. 2 as w grows; its end-effector error J dq - dx_r = -(I + w J W^-1 J^T)^-1 (dx_r -
J dq_N) is of order 1/(w sigma_min^2) relative (sigma_min: J's smallest singular value),
about 1e-4..1e-3 here with w = 1e4. The strict hqp has no such error.
"""

from __future__ import annotations

import numpy as np

from wmm_qp.control.controller import Controller
from wmm_qp.control.qp import QpBackend, make_backend
from wmm_qp.control.solve import StackSolution, solve_stack
from wmm_qp.errors import WmmError


class StackController(Controller):
    """``hqp`` (strict levels) or ``wqp`` (one level), on ``backend`` (default: the one
    [controller] ``solver`` names)."""

    def __init__(
        self, cfg, feae, robot, dt_s: float, stack=None, backend=None, obstacles=()
    ) -> None:
        super().__init__(cfg, feae, robot, dt_s, stack, obstacles)
        self.kind = cfg.kind
        if cfg.kind == "wqp" and len(self.stack.levels) != 1:
            raise WmmError(
                f"wqp solves one weighted level; this stack has {len(self.stack.levels)}"
                " (declare one level, or use hqp)"
            )
        self.backend: QpBackend = backend if backend is not None else make_backend(cfg.solver)

    def reset(self, dq_prev: np.ndarray | None = None) -> None:
        super().reset(dq_prev)
        self.backend.reset()

    def _solve(self, configuration) -> StackSolution:
        return solve_stack(configuration, self.stack, self.dt_s, self.backend, self.cfg)
