"""Backends through qpsolvers (a new solver instance every call)."""

from __future__ import annotations

import numpy as np
import proxsuite
import qpsolvers
import scipy.sparse as sp

from wmm_qp.control.qp.backend import QpBackend, checked
from wmm_qp.control.qp.problem import QpProblem
from wmm_qp.errors import SolverError

# our name -> (qpsolvers name, settings for tight, comparable solutions)
QPSOLVERS_BACKENDS: dict[str, tuple[str, dict]] = {
    # proxqp's default start, the unconstrained minimiser, lies far out where P is nearly
    # singular (a proximal level's), and from there it called feasible levels infeasible
    "proxsuite": (
        "proxqp",
        {
            "eps_abs": 1e-10,
            "eps_rel": 0.0,
            "max_iter": 100000,
            "initial_guess": proxsuite.proxqp.InitialGuess.NO_INITIAL_GUESS,
        },
    ),
    "osqp": (
        "osqp",
        {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 50000},
    ),
    "daqp": ("daqp", {}),
    "quadprog": ("quadprog", {}),
    "clarabel": ("clarabel", {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}),
    "piqp": ("piqp", {"eps_abs": 1e-9, "eps_rel": 1e-10}),
}
_SPARSE = {"osqp", "clarabel"}  # qpsolvers converts for these anyway (with a warning)


class QpsolversBackend(QpBackend):
    """``qpsolvers.solve_problem`` with the named solver; exceptions become SolverError."""

    def __init__(self, name: str) -> None:
        if name not in QPSOLVERS_BACKENDS:
            raise ValueError(f"not a qpsolvers backend: {name!r}")
        self.name = name
        self.solver, self.settings = QPSOLVERS_BACKENDS[name]

    def solve(self, problem: QpProblem, slot: str = "") -> np.ndarray:
        P, G, A = problem.P, problem.G, problem.A
        if self.solver in _SPARSE:
            P = sp.csc_matrix(P)
            G = None if G is None else sp.csc_matrix(G)
            A = None if A is None else sp.csc_matrix(A)
        qp = qpsolvers.Problem(P, problem.c, G, problem.h, A, problem.b, problem.lb, problem.ub)
        # tight settings first (backends agree to 1e-5); on a nearly degenerate problem
        # some report a false infeasibility there, so retry once with their defaults
        for settings in (self.settings, {}):
            try:
                result = qpsolvers.solve_problem(qp, solver=self.solver, **settings)
            except Exception as exc:  # each backend raises its own types
                raise SolverError(f"{self.name}: {exc}") from exc
            if result.found and result.x is not None and np.all(np.isfinite(result.x)):
                return checked(result.x, self.name)
        raise SolverError(f"{self.name}: no solution found")
