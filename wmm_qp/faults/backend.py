"""A QP-backend wrapper that raises, or hands the real solver an infeasible problem."""

from __future__ import annotations

import dataclasses

import numpy as np

from wmm_qp.control.qp.backend import QpBackend
from wmm_qp.control.qp.problem import HardConstraints, LeastSquaresLevel, QpProblem
from wmm_qp.errors import SolverError
from wmm_qp.faults.injector import INFEASIBLE, SOLVER_RAISES, FaultInjector


class InjectedSolverError(RuntimeError):
    """The ``unexpected`` solver exception: not a SolverError, as a bug would raise."""


class FaultyBackend(QpBackend):
    """``inner`` (a real backend), faulty during the ``[faults]`` windows.

    - solver raises: ``solve`` / ``solve_hierarchy`` raise SolverError (or, with
      ``solver_exception = "unexpected"``, :class:`InjectedSolverError`) without solving;
    - infeasible: two rows are appended to G x <= h, x_k <= -1 and -x_k <= -1 (x_k >= 1,
      k = ``infeasible_joint``, rad/s or m/s): conflicting bounds, solved by the real
      solver, which must report the problem infeasible (or return something the
      controller's own feasibility check refuses).
    """

    def __init__(self, inner: QpBackend, injector: FaultInjector) -> None:
        self.inner = inner
        self.injector = injector
        self.name = inner.name
        self.calls_faulted = 0

    def _raise_if_active(self) -> int:
        mask = self.injector.mask()
        if mask & SOLVER_RAISES:
            self.calls_faulted += 1
            if self.injector.cfg.solver_exception == "unexpected":
                raise InjectedSolverError(f"{self.name}: injected unexpected solver exception")
            raise SolverError(f"{self.name}: injected solver failure")
        return mask

    def _conflict(self, n: int, G: np.ndarray | None, h: np.ndarray | None):
        k = self.injector.cfg.infeasible_joint
        rows = np.zeros((2, n))
        rows[0, k], rows[1, k] = 1.0, -1.0
        G2 = rows if G is None else np.vstack([G, rows])
        h2 = np.array([-1.0, -1.0]) if h is None else np.concatenate([h, [-1.0, -1.0]])
        self.calls_faulted += 1
        return G2, h2

    def solve(self, problem: QpProblem, slot: str = "") -> np.ndarray:
        if self._raise_if_active() & INFEASIBLE:
            G, h = self._conflict(problem.n, problem.G, problem.h)
            problem = dataclasses.replace(problem, G=G, h=h)
            slot = f"{slot}/faulted"  # a warm-started backend keeps shapes per slot
        return self.inner.solve(problem, slot=slot)

    def solve_hierarchy(
        self, levels: list[LeastSquaresLevel], hard: HardConstraints, regularisation: float
    ) -> list[np.ndarray]:
        if self._raise_if_active() & INFEASIBLE:
            G, h = self._conflict(levels[0].A.shape[1], hard.G, hard.h)
            hard = dataclasses.replace(hard, G=G, h=h)
        return self.inner.solve_hierarchy(levels, hard, regularisation)
