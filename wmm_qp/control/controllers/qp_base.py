"""What the QP controllers share: the backend, the torque-recovery level, the checks."""

from __future__ import annotations

import numpy as np

from wmm_qp.control.controllers.base import Bounds, Controller, _norm
from wmm_qp.control.controllers.status import (
    FALLBACK,
    OK,
    PRIMARY_STUCK,
    RECOVERING,
    SECONDARY_FAILED,
)
from wmm_qp.control.qp import HardConstraints, QpProblem, make_backend
from wmm_qp.errors import SolverError

_FEASIBILITY_TOL = 1e-6  # rad/s on the box rows, rad/s or Nm on the others


class QpController(Controller):
    """Base of hqp and wqp. Each tick:

    0. recovery (only when q already violates a torque bound): minimise the violated
       rows' distance to torque_recovery_gain x their violation (the part to remove this
       tick), subject to every other bound; those rows are
       then bounded by what this level reached (so later levels keep it);
    1. the controller's own levels (``_levels``) under the hard bounds;
    2. checks: finite, inside every bound (box clipped; a row broken by more than
       1e-6 means failure). A solution that fails them is replaced by the controller's
       alternative if it passes (``_alternative``: hqp's level-1 optimum, status
       secondary_failed); else the safe command is sent: level 0's solution if there
       was one, else the braking command (``Bounds.braking_command``: zero velocity
       unless an acceleration bound forbids stopping within one tick).
    """

    def __init__(self, cfg, feae, robot, dt_s: float) -> None:
        super().__init__(cfg, feae, robot, dt_s)
        self.backend = make_backend(cfg.solver)

    def reset(self, dq_prev: np.ndarray | None = None) -> None:
        super().reset(dq_prev)
        self.backend = make_backend(self.cfg.solver)

    def _solve(self, dx_r: np.ndarray, bounds: Bounds):
        # the safe command is only needed on a fallback: the braking command, computed
        # then (it reads only the bounds), or level 0's solution once there is one
        safe = None
        recovering = bounds.violated_rows.size > 0
        h = bounds.h.copy()
        if recovering:
            try:
                safe = self._recover(bounds, h)
            except SolverError:
                return bounds.braking_command(), FALLBACK, (), True
        hard = HardConstraints(bounds.G, h, bounds.lb, bounds.ub)
        try:
            dq, secondary_ok = self._levels(dx_r, hard)
        except SolverError:
            return self._safe(safe, bounds), FALLBACK, (), True
        lb, ub, G = bounds.lb, bounds.ub, bounds.G
        dq = np.minimum(np.maximum(dq, lb), ub)  # np.clip's result, without its wrapper
        if G.shape[0] and (G @ dq - h).max() > _FEASIBILITY_TOL:
            alt = self._alternative()
            if alt is None:
                return self._safe(safe, bounds), FALLBACK, (), True
            dq, secondary_ok = np.minimum(np.maximum(alt, lb), ub), False
            if (G @ dq - h).max() > _FEASIBILITY_TOL:
                return self._safe(safe, bounds), FALLBACK, (), True
        residual = _norm(self.configuration.J @ dq - dx_r)
        self._residual_of = (dq, residual)  # _output reports the same number
        if residual > self.cfg.stuck_tol:
            status = PRIMARY_STUCK
        elif recovering:
            status = RECOVERING
        elif not secondary_ok:
            status = SECONDARY_FAILED
        else:
            status = OK
        bounds.h = h
        return dq, status, self._active(dq, bounds), False

    @staticmethod
    def _safe(safe: np.ndarray | None, bounds: Bounds) -> np.ndarray:
        return bounds.braking_command() if safe is None else safe

    def _recover(self, bounds: Bounds, h: np.ndarray) -> np.ndarray:
        """Level 0: bring the violated torque rows back toward their bounds."""
        rows = bounds.violated_rows
        A0 = bounds.G[rows]
        # remove a fraction of the violation per tick: a full step in one tick would
        # ask the arm for a fast, torque-hungry motion exactly when it has no torque left
        b0 = self.cfg.torque_recovery_gain * bounds.h_raw[rows]
        P = A0.T @ A0 + self.cfg.regularisation * np.eye(self.robot.nq)
        problem = QpProblem(P, -(A0.T @ b0), bounds.G, h, None, None, bounds.lb, bounds.ub)
        x0 = self.backend.solve(problem, slot="recovery")
        # a little room (1e-4 Nm) so the later levels are not pinned to a single point
        h[rows] = np.maximum(A0 @ x0, b0) + 1e-4
        return np.clip(x0, bounds.lb, bounds.ub)

    def _levels(self, dx_r: np.ndarray, hard: HardConstraints) -> tuple[np.ndarray, bool]:
        """(dq, whether the secondary objective was solved)."""
        raise NotImplementedError

    def _alternative(self) -> np.ndarray | None:
        """A second candidate of this tick's ``_levels`` call, tried when its solution
        breaks a bound (None: there is none)."""
        return None
