"""The secondary task: FEAE gradient ascent plus regularisation, ||dq - dq_N||^2.

Expanded, ||dq - dq_N||^2 = ||dq||^2 - 2 dq_N^T dq + const: the linear term climbs H
(dq_N = k_N [0; grad H], eq. 30) and the quadratic term is the least-norm
regularisation. With this exact proportion, and the primary task as a constraint, the
minimiser is eq. 2: dq = J+ dx_r + (I - J+ J) dq_N.
"""

from __future__ import annotations

import mink
import numpy as np

from wmm_qp.tasks_qp.configuration import WmmConfiguration


class FeaeTask(mink.Task):
    """dq = dq_N (10 rows) in mink's displacement form: identity Jacobian, e = -dq_N dt."""

    def __init__(self, nv: int, dt_s: float, cost: float = 1.0) -> None:
        super().__init__(cost=np.full(nv, float(cost)))
        self.dt_s = float(dt_s)
        self._eye = np.eye(nv)

    def compute_error(self, configuration: WmmConfiguration) -> np.ndarray:
        return -configuration.dq_n * self.dt_s

    def compute_jacobian(self, configuration: WmmConfiguration) -> np.ndarray:
        return self._eye
