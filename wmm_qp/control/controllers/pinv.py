"""The baseline: eq. 2, dq = J+ dx_r + (I - J+ J) dq_N, with dq_N from eq. 30.

With ``arm_velocity_weight`` w != 1 the pseudoinverse is the weighted one,
J+_W = W^-1 J^T (J W^-1 J^T)^-1, W = diag(1, 1, 1, w, ..., w): the minimiser of
(dq - dq_N)^T W (dq - dq_N) subject to J dq = dx_r, as in the QP controllers.
"""

from __future__ import annotations

import numpy as np

from wmm_qp.control.controllers.base import Bounds, Controller
from wmm_qp.control.controllers.status import BOUNDS_VIOLATED, OK


class PinvController(Controller):
    """The paper's pseudoinverse law, unchanged: no bound is enforced. A command that
    breaks one is sent as it is, with status ``bounds_violated`` and the broken bounds
    named in ``active_bounds`` (counted, never silent)."""

    kind = "pinv"

    def _solve(self, dx_r: np.ndarray, bounds: Bounds):
        J = self.configuration.J
        dq_n = self.configuration.dq_n
        if self.cfg.arm_velocity_weight == 1.0:
            J_pinv = np.linalg.pinv(J)
        else:
            JWi = J / self.joint_weight  # J W^-1
            J_pinv = JWi.T @ np.linalg.pinv(JWi @ J.T)
        dq = J_pinv @ (dx_r - J @ dq_n) + dq_n  # = J+ dx_r + (I - J+ J) dq_N
        broken = []
        tol = 1e-9
        for i in np.flatnonzero(dq > bounds.ub + tol):
            broken.append(self._name(i, bounds) + "_upper")
        for i in np.flatnonzero(dq < bounds.lb - tol):
            broken.append(self._name(i, bounds) + "_lower")
        broken += [bounds.row_names[i] for i in bounds.violations(dq)]
        return dq, (BOUNDS_VIOLATED if broken else OK), tuple(broken), False

    def _name(self, i: int, bounds: Bounds) -> str:
        return (self._pos_names if bounds.box_from_position[i] else self._speed_names)[i]
