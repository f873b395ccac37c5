"""The solve of a stack at one configuration, a free function as mink's ``solve_ik``:

    solution = solve_stack(configuration, stack, dt, backend)
    solution.dq, solution.status, solution.levels

It keeps nothing between calls; what a controller remembers from tick to tick (the
previous command, the backend's warm starts, FEAE's schedule) is in the configuration
it is given and the objects it passes. Each call, on the bounds of the stack's
constraints (:mod:`wmm_qp.control.stack.bounds`):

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

The status of every level (``StackSolution.levels``): ``solved`` (the command keeps its
optimum), ``dropped`` (it failed, or a level above it did, or the command is a
fallback) or ``empty`` (no rows this tick).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wmm_qp.compiled import RV, M, V, kernel
from wmm_qp.control.config import ControllerConfig
from wmm_qp.control.qp import HardConstraints, QpBackend
from wmm_qp.control.qp.levels import least_squares
from wmm_qp.control.stack import BoundSet, Stack
from wmm_qp.errors import LevelFailedError, SolverError
from wmm_qp.status import FALLBACK, OK, PRIMARY_STUCK, RECOVERING, SECONDARY_FAILED

_FEASIBILITY_TOL = 1e-6  # rad/s on the box rows, rad/s or Nm on the others
SOLVED, DROPPED, EMPTY = "solved", "dropped", "empty"
_DEFAULTS = ControllerConfig()
_forced_backend = None  # daqp's dense solver, made on first use (_forced_error)


@dataclass
class StackSolution:
    """A solve's command and what it decided: its status (:mod:`wmm_qp.status`),
    the bounds it kept, and the status of each of the stack's levels (``levels``)."""

    dq: np.ndarray
    status: str
    bounds: BoundSet
    failed: bool = False
    residual: float | None = None  # the primary residual when the solve computed it
    active: tuple[str, ...] = ()
    excess: float | None = None  # bounds.excess(dq) when the solve computed it
    forced: np.ndarray | None = None  # the primary's error the bounds force
    levels: tuple[str, ...] = ()


def norm(x: np.ndarray) -> float:
    """||x|| of a real vector, as np.linalg.norm computes it (sqrt of x . x)."""
    return math.sqrt(x @ x)  # IEEE sqrt: np.sqrt's result


def solve_stack(
    configuration, stack: Stack, dt: float, backend: QpBackend, settings=None
) -> StackSolution:
    """The command of ``stack`` at ``configuration`` over the control period ``dt`` (s)
    on ``backend`` (module docstring). ``settings``: an object with the [controller]
    options ``regularisation``, ``stuck_tol`` and ``torque_recovery_gain`` (default:
    their defaults)."""
    settings = _DEFAULTS if settings is None else settings
    bounds = stack.bounds(configuration, dt)
    n_levels = len(stack.levels)
    safe = None
    recovering = bounds.violated.size > 0
    if recovering:
        try:
            safe, bounds = _recover(bounds, backend, settings)
        except SolverError:
            return _fallback(bounds.braking_command(), bounds, n_levels)
    levels, primary = stack.level_rows(configuration)
    try:
        solutions, complete = _hierarchy(levels, bounds, backend, settings.regularisation)
    except SolverError:
        return _fallback(_safe(safe, bounds), bounds, n_levels)
    checked = _first_inside(solutions, complete, bounds)
    if checked is None:
        return _fallback(_safe(safe, bounds), bounds, n_levels)
    dq, kept, excess = checked
    lowest_ok = complete and kept == len(levels) - 1
    A1, b1 = primary
    residual = norm(A1 @ dq - b1) if A1.shape[0] else 0.0
    # the bounds' share is at most the command's own error (the command is within them)
    forced = None
    if residual > settings.stuck_tol:
        forced = _forced_error(configuration, stack, levels[0], primary, bounds, settings)
    held_back = residual if forced is None else norm(forced)
    status = _status(held_back > settings.stuck_tol, recovering, lowest_ok)
    return StackSolution(
        dq, status, bounds, residual=residual, active=bounds.active(dq), excess=excess,
        forced=forced, levels=_level_status(n_levels, levels, kept),
    )  # fmt: skip


def _status(stuck: bool, recovering: bool, lowest_ok: bool) -> str:
    if stuck:
        return PRIMARY_STUCK
    if recovering:
        return RECOVERING
    return OK if lowest_ok else SECONDARY_FAILED


def _fallback(dq: np.ndarray, bounds: BoundSet, n_levels: int) -> StackSolution:
    return StackSolution(dq, FALLBACK, bounds, failed=True, levels=(DROPPED,) * n_levels)


def _level_status(n_levels: int, levels, kept: int) -> tuple[str, ...]:
    """Each stack level's status: the solved levels up to the kept solution's."""
    out = [EMPTY] * n_levels
    for p, level in enumerate(levels):
        out[level.index] = SOLVED if p <= kept else DROPPED
    return tuple(out)


def _hierarchy(levels, bounds: BoundSet, backend, reg: float) -> tuple[list[np.ndarray], bool]:
    """Every level's solution, and whether the lowest level was solved. Where a lower
    level fails, the solutions of the levels above it (the backend's, or a re-solve
    without the lowest level, and then without the next)."""
    if not levels:
        raise SolverError("the stack has no level with rows this tick")
    hard = HardConstraints(bounds.G, bounds.h, bounds.lb, bounds.ub)
    for k in range(len(levels), 0, -1):
        try:
            return backend.solve_hierarchy(levels[:k], hard, reg), k == len(levels)
        except LevelFailedError as exc:
            return exc.solutions, False
        except SolverError:
            if k == 1:
                raise
    raise AssertionError("unreachable")  # pragma: no cover


def _first_inside(solutions, complete: bool, bounds: BoundSet):
    """(dq, the index of the level whose solution it is, its excess over the bounds) for
    the deepest solution that is inside the bounds once clipped to the box; None if none
    is."""
    for k in range(len(solutions) - 1, -1, -1):
        dq, worst = _clipped(solutions[k], bounds.lb, bounds.ub, bounds.G, bounds.h)
        if worst <= _FEASIBILITY_TOL:
            # inside the box (clipped): only the rows can be out, by at most the tol
            return dq, k, max(worst, 0.0)
    return None


def _forced_error(configuration, stack: Stack, level, primary, bounds: BoundSet, settings):
    """The first objective's error that the bounds force (``Objective.error`` at the best
    dq* within them for that objective alone; daqp, whatever the backend), where its
    level weighs it against others (wqp): the rest of the command's error is the level's
    trade, which eq. 3's K_x corrects (in the target's units, whatever the objective's
    row scaling).
    None where the objective is its level alone: its error is then the bounds'.
    Where that solve fails, the command's own error (the cautious side)."""
    global _forced_backend
    A1, b1 = primary
    if level.A is A1 or not A1.shape[0]:
        return None
    if _forced_backend is None:
        # the bounds' share of a shared first level's error is the problem's, not the
        # backend's: daqp's bounded active set, never an ALM's crawl (qpsolvers' proxsuite
        # spent 204 s on one such infeasible-to-meet solve)
        from wmm_qp.control.qp.daqp_direct import DaqpDirectBackend

        _forced_backend = DaqpDirectBackend()
    hard = HardConstraints(bounds.G, bounds.h, bounds.lb, bounds.ub)
    try:
        dq_alone = least_squares(_forced_backend, A1, b1, hard, settings.regularisation, "alone")
    except SolverError:
        return None
    return stack.primary.error(configuration, dq_alone)


def _safe(safe: np.ndarray | None, bounds: BoundSet) -> np.ndarray:
    return bounds.braking_command() if safe is None else safe


def _recover(bounds: BoundSet, backend, settings) -> tuple[np.ndarray, BoundSet]:
    """Level 0: bring the broken rows back toward their bounds; (its solution, the
    bounds with those rows tightened to what it reached)."""
    rows = bounds.violated
    A0 = bounds.G[rows]
    # remove a fraction of the violation per tick: a full step in one tick would
    # ask the arm for a fast, torque-hungry motion exactly when it has no torque left
    b0 = settings.torque_recovery_gain * bounds.h_raw[rows]
    hard = HardConstraints(bounds.G, bounds.h, bounds.lb, bounds.ub)
    x0 = least_squares(backend, A0, b0, hard, settings.regularisation, "recovery")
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
