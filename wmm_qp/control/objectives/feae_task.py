"""The secondary task: FEAE gradient ascent plus regularisation, ||dq - dq_N||^2.

Expanded, ||dq - dq_N||^2 = ||dq||^2 - 2 dq_N^T dq + const: the linear term climbs H
(dq_N = k_N [0; grad H], eq. 30) and the quadratic term is the least-norm
regularisation. With this exact proportion, and the primary task as a constraint, the
minimiser is eq. 2: dq = J+ dx_r + (I - J+ J) dq_N.
"""

from __future__ import annotations

import mink
import numpy as np

from wmm_qp.control.objectives.configuration import WmmConfiguration


class FeaeTask(mink.Task):
    """sqrt(W) dq = sqrt(W) dq_N (10 rows) in mink's displacement form: Jacobian sqrt(W),
    e = -sqrt(W) dq_N dt, so the level minimises (dq - dq_N)^T W (dq - dq_N). W is the
    joint-velocity weight (identity by default: eq. 2)."""

    def __init__(
        self, nv: int, dt_s: float, cost: float = 1.0, joint_weight: np.ndarray | None = None
    ) -> None:
        super().__init__(cost=np.full(nv, float(cost)))
        self.dt_s = float(dt_s)
        w = np.ones(nv) if joint_weight is None else np.asarray(joint_weight, dtype=float)
        if w.shape != (nv,) or np.any(w <= 0):
            raise ValueError(f"joint_weight must be {nv} positive numbers")
        self._sqrt_w = np.sqrt(w)
        self._jac = np.diag(self._sqrt_w)

    def compute_error(self, configuration: WmmConfiguration) -> np.ndarray:
        return -self._sqrt_w * configuration.dq_n * self.dt_s

    def compute_jacobian(self, configuration: WmmConfiguration) -> np.ndarray:
        return self._jac
