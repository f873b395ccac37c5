"""The stack controllers: ``hqp`` solves the stack strictly (lexicographically), ``wqp``
a one-level stack as one weighted QP.

Each tick, on the bounds of the stack's constraints (:mod:`wmm_qp.control.stack.bounds`):

0. recovery, only when q already breaks a ``NO_WORSE`` row (a torque bound): minimise
   the broken rows' distance to ``torque_recovery_gain`` x their violation (the part to
   remove this tick) within every other bound; those rows are then bounded by what this
   level reached, so the levels below keep it;
1. the stack's levels, each at the optimum it can reach while the levels above keep
   theirs (``QpBackend.solve_hierarchy``: one well-conditioned QP per level, the
   sequential formulation of :mod:`wmm_qp.control.qp.levels`, or daqp's prioritised
   call, which falls back to it); level 0 is solved the same way;
   if the solve fails, it is retried without its lowest level, then the next, down to
   the first (status ``secondary_failed`` when a lower level was dropped);
2. checks: finite, inside every bound (box clipped; a row broken by more than 1e-6 means
   failure). A solution that fails them is replaced by the optimum of a higher level if
   that one passes (status ``secondary_failed``); else the safe command is sent: level
   0's solution if there was one, else the braking command (status ``fallback``).

``primary_stuck``: the stack's first objective (the end effector's twist) is not met,
||A_1 dq - b_1|| > ``stuck_tol``. The sequential formulation only leaves the first level
unmet after a solve of its own (``min ||dq||^2`` with every row met, the Hessian I) found
the bounds forbid it, so a stuck tick is one where the task cannot be met within the
bounds. Where the first objective shares its level with others (wqp), the command misses
it by the level's trade as well; there the test is on the error of the best command
within the bounds for it alone (``_forced_error``), which is also what the admittance's
back-calculation takes. With no bound active the default two-level stack gives
eq. 2 exactly (a property test).

``wqp``, the default one-level stack (mink's way):

    min  w ||J dq - dx_r||^2 + w_h ||A_h dq - b_h||^2 + (dq - dq_N)^T W (dq - dq_N)

(w = ``wqp_task_weight``, w_h = ``wqp_headroom_weight``). With no bound active its
minimiser is (w J^T J + W)^-1 (w J^T dx_r + W dq_N): it tends to eq. 2 as w grows; its
end-effector error J dq - dx_r = -(I + w J W^-1 J^T)^-1 (dx_r - J dq_N) is of order
1/(w sigma_min^2) relative (sigma_min: J's smallest singular value), about 1e-4..1e-3 here
with w = 1e4. The strict hqp has no such error.
"""

from __future__ import annotations

import math

import numpy as np

from wmm_qp.compiled import RV, M, V, kernel
from wmm_qp.control.controller import Controller, Decision, norm
from wmm_qp.control.qp import HardConstraints, QpBackend, make_backend
from wmm_qp.control.qp.daqp_direct import DaqpDirectBackend
from wmm_qp.control.qp.levels import least_squares
from wmm_qp.control.stack import BoundSet
from wmm_qp.errors import LevelFailedError, SolverError, WmmError
from wmm_qp.status import FALLBACK, OK, PRIMARY_STUCK, RECOVERING, SECONDARY_FAILED

_FEASIBILITY_TOL = 1e-6  # rad/s on the box rows, rad/s or Nm on the others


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
        # the bounds' share of a shared first level's error is the problem's, not the
        # backend's: daqp's bounded active set, never an ALM's crawl (qpsolvers' proxsuite
        # spent 204 s on one such infeasible-to-meet solve)
        self._forced_backend = DaqpDirectBackend()

    def reset(self, dq_prev: np.ndarray | None = None) -> None:
        super().reset(dq_prev)
        self.backend.reset()

    def _solve(self, state, bounds: BoundSet) -> Decision:
        safe = None
        recovering = bounds.violated.size > 0
        if recovering:
            try:
                safe, bounds = self._recover(bounds)
            except SolverError:
                return Decision(bounds.braking_command(), FALLBACK, bounds, failed=True)
        levels, primary = self.stack.level_rows(state)
        try:
            solutions, complete = self._hierarchy(levels, bounds)
        except SolverError:
            return Decision(self._safe(safe, bounds), FALLBACK, bounds, failed=True)
        checked = self._first_inside(solutions, complete, bounds)
        if checked is None:
            return Decision(self._safe(safe, bounds), FALLBACK, bounds, failed=True)
        dq, lowest_ok, excess = checked
        A1, b1 = primary
        residual = norm(A1 @ dq - b1) if A1.shape[0] else 0.0
        # the bounds' share is at most the command's own error (the command is within them)
        forced = None
        if residual > self.cfg.stuck_tol:
            forced = self._forced_error(state, levels[0], A1, b1, bounds)
        held_back = residual if forced is None else norm(forced)
        if held_back > self.cfg.stuck_tol:
            status = PRIMARY_STUCK
        elif recovering:
            status = RECOVERING
        elif not lowest_ok:
            status = SECONDARY_FAILED
        else:
            status = OK
        active = bounds.active(dq)
        return Decision(
            dq, status, bounds, residual=residual, active=active, excess=excess, forced=forced
        )

    def _hierarchy(self, levels, bounds: BoundSet) -> tuple[list[np.ndarray], bool]:
        """Every level's solution, and whether the lowest level was solved. Where a lower
        level fails, the solutions of the levels above it (the backend's, or a re-solve
        without the lowest level, and then without the next)."""
        if not levels:
            raise SolverError("the stack has no level with rows this tick")
        hard = HardConstraints(bounds.G, bounds.h, bounds.lb, bounds.ub)
        reg = self.cfg.regularisation
        for k in range(len(levels), 0, -1):
            try:
                return self.backend.solve_hierarchy(levels[:k], hard, reg), k == len(levels)
            except LevelFailedError as exc:
                return exc.solutions, False
            except SolverError:
                if k == 1:
                    raise
        raise AssertionError("unreachable")  # pragma: no cover

    @staticmethod
    def _first_inside(solutions, complete: bool, bounds: BoundSet):
        """(dq, whether it is the lowest level's, its excess over the bounds) for the
        deepest solution that is inside the bounds once clipped to the box; None if none
        is."""
        candidates = [(solutions[-1], complete)] + [(x, False) for x in solutions[-2::-1]]
        for x, lowest in candidates:
            dq, worst = _clipped(x, bounds.lb, bounds.ub, bounds.G, bounds.h)
            if worst <= _FEASIBILITY_TOL:
                # inside the box (clipped): only the rows can be out, by at most the tol
                return dq, lowest, max(worst, 0.0)
        return None

    def _forced_error(self, state, level, A1: np.ndarray, b1: np.ndarray, bounds: BoundSet):
        """The end effector's twist error that the bounds force, J dq* - dx_r at the best
        dq* within them for the first objective alone (daqp, whatever the backend), where
        its level weighs it against others (wqp): the rest of the command's error is the
        level's trade, which eq. 3's K_x corrects (in the twist's units, whatever the
        objective's row scaling).
        None where the objective is its level alone: its error is then the bounds'.
        Where that solve fails, the command's own error (the cautious side)."""
        if level.A is A1 or not A1.shape[0]:
            return None
        hard = HardConstraints(bounds.G, bounds.h, bounds.lb, bounds.ub)
        try:
            dq_alone = least_squares(
                self._forced_backend, A1, b1, hard, self.cfg.regularisation, "alone"
            )
        except SolverError:
            return None
        return state.J @ dq_alone - state.dx_r_world

    @staticmethod
    def _safe(safe: np.ndarray | None, bounds: BoundSet) -> np.ndarray:
        return bounds.braking_command() if safe is None else safe

    def _recover(self, bounds: BoundSet) -> tuple[np.ndarray, BoundSet]:
        """Level 0: bring the broken rows back toward their bounds; (its solution, the
        bounds with those rows tightened to what it reached)."""
        rows = bounds.violated
        A0 = bounds.G[rows]
        # remove a fraction of the violation per tick: a full step in one tick would
        # ask the arm for a fast, torque-hungry motion exactly when it has no torque left
        b0 = self.cfg.torque_recovery_gain * bounds.h_raw[rows]
        hard = HardConstraints(bounds.G, bounds.h, bounds.lb, bounds.ub)
        x0 = least_squares(self.backend, A0, b0, hard, self.cfg.regularisation, "recovery")
        h = bounds.h.copy()
        # a little room (1e-4 Nm) so the later levels are not pinned to a single point
        h[rows] = np.maximum(A0 @ x0, b0) + 1e-4
        return np.clip(x0, bounds.lb, bounds.ub), bounds.with_h(h)


@kernel((RV, V, V, M, V))
def _clipped(x, lb, ub, G, h):  # pragma: no cover - compiled
    """(dq = min(max(x, lb), ub) (np.clip's numbers, NaN kept), max_i (g_i dq - h_i),
    -inf without rows, NaN if a row's is), in one compiled call."""
    dq = np.empty(x.size)
    for j in range(x.size):
        v = x[j]
        if v < lb[j]:
            v = lb[j]
        if v > ub[j]:
            v = ub[j]
        dq[j] = v
    worst = -math.inf
    for i in range(G.shape[0]):
        v = -h[i]
        for j in range(x.size):
            v += G[i, j] * dq[j]
        if math.isnan(v):
            return dq, v
        worst = max(worst, v)
    return dq, worst
