"""Direct path: daqp's dense solver called without qpsolvers, the default backend.

daqp is a dual active-set solver: on the small dense QPs of a tick (10 variables, some
tens of rows) it finds the exact active set in a few iterations, in microseconds, and
its time per solve is bounded by its iteration count (no inner loop that can crawl, as
an augmented-Lagrangian solver's can from a far warm start). It factors the Hessian, so
it needs a positive definite one: the hierarchy's sequential formulation
(:mod:`wmm_qp.control.qp.levels`) gives every level a Hessian of condition at most 1e7.

``primal_tol`` is 1e-9 (daqp's default, 1e-6, is the tolerance the controller's own
solution check allows in all: a solution at it is one rounding away from refused).
A solve that ends in anything but an optimum (infeasible, cycling, iteration limit)
raises SolverError.
"""

from __future__ import annotations

import daqp
import numpy as np

from wmm_qp.compiled import OM, OV, M, V, kernel
from wmm_qp.control.qp.backend import QpBackend, checked
from wmm_qp.control.qp.problem import QpProblem
from wmm_qp.errors import SolverError

BIG = 1e30  # daqp's stand-in for an infinite bound
OPTIMAL = (1, 2)  # optimal; optimal with soft constraints relaxed
MAX_SHAPES = 64


class _Single:
    """daqp's arrays for one QP shape (n variables, m_g rows of G, m_a of A): A = [G; A],
    bu = [ub; h; b], bl = [lb; -inf; b], sense 0 on the bounds and G, 5 (equality) on A;
    built once, a call copies the problem's numbers in (np.vstack's arrays)."""

    def __init__(self, n: int, m_g: int, m_a: int) -> None:
        self.n, self.m_g = n, m_g
        self.A = np.zeros((m_g + m_a, n))
        self.bu = np.zeros(n + m_g + m_a)
        self.bl = np.zeros(n + m_g + m_a)
        self.bl[n : n + m_g] = -BIG
        self.sense = np.zeros(n + m_g + m_a, dtype=np.int32)
        self.sense[n + m_g :] = 5

    def fill(self, problem: QpProblem) -> None:
        n, m_g, A, bu, bl = self.n, self.m_g, self.A, self.bu, self.bl
        put_hard(A, bu, bl, problem.G, problem.h, problem.lb, problem.ub)
        if problem.A is not None and problem.A.shape[0]:
            A[m_g:] = problem.A
            bu[n + m_g :] = problem.b
            bl[n + m_g :] = problem.b


@kernel((M, V, V, OM, OV, OV, OV))
def put_hard(A, bu, bl, G, h, lb, ub):  # pragma: no cover - compiled
    """The hard constraints into daqp's arrays: bu[:n] = min(ub, BIG), bl[:n] =
    max(lb, -BIG) (+-BIG where absent), A[:m_g] = G, bu[n:n + m_g] = min(h, BIG)."""
    n = A.shape[1]
    for j in range(n):
        bu[j] = BIG if ub is None else min(ub[j], BIG)
        bl[j] = -BIG if lb is None else max(lb[j], -BIG)
    if G is not None:
        for i in range(G.shape[0]):
            A[i] = G[i]
            bu[n + i] = min(h[i], BIG)


class DaqpDirectBackend(QpBackend):
    """daqp called directly on each level's dense QP (the sequential formulation)."""

    name = "daqp-direct"

    def __init__(self, primal_tol: float = 1e-9, rho_soft: float = 1e-9) -> None:
        if not (primal_tol > 0 and rho_soft > 0):
            raise ValueError("primal_tol and rho_soft must be positive")
        self.settings = {"primal_tol": float(primal_tol), "rho_soft": float(rho_soft)}
        self._single: dict[tuple, _Single] = {}

    def reset(self) -> None:
        """daqp keeps nothing between calls (each call starts cold)."""

    def solve(self, problem: QpProblem, slot: str = "") -> np.ndarray:
        n = problem.n
        m_g = 0 if problem.G is None else problem.G.shape[0]
        m_a = 0 if problem.A is None else problem.A.shape[0]
        key = (n, m_g, m_a)
        st = self._single.get(key)
        if st is None:
            if len(self._single) >= MAX_SHAPES:
                self._single.clear()
            st = self._single[key] = _Single(n, m_g, m_a)
        st.fill(problem)
        x, flag = self.call(problem.P, problem.c, st.A, st.bu, st.bl, st.sense)
        if flag not in OPTIMAL:
            raise SolverError(f"{self.name}: exit flag {flag}")
        return checked(x, self.name)

    def call(self, H, f, A, bu, bl, sense, **kwargs) -> tuple[np.ndarray, int]:
        """daqp.solve with this backend's settings: (x, exit flag); SolverError if it
        raises."""
        try:
            x, _, flag, _ = daqp.solve(H, f, A, bu, bl, sense, **self.settings, **kwargs)
        except Exception as exc:
            raise SolverError(f"{self.name}: {exc}") from exc
        return np.array(x), int(flag)
