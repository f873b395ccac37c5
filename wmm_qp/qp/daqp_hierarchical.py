"""Direct path: daqp's prioritised solve, the whole hierarchy in one call.

``daqp.solve`` with ``break_points`` treats its constraint list as priority groups:
the first group (simple bounds, then G x <= h) is kept, each following group is met as
well as the groups above allow, in the least-squares sense of its violations; the
Hessian term (here regularisation * I) is the lowest priority. A single QP goes to
plain ``daqp.solve``.

Why each level gets residual variables. daqp normalises every constraint row before
it solves (its least-distance form divides row i by its norm), so the violation a
soft group minimises is sum_i ((a_i x - b_i) / ||a_i||)^2: a row-weighted least
squares, not ||A_k x - b_k||^2. With the level's rows as they are, the end-effector
level of a speed-capped tick reached a residual of 1.056 where the sequential QPs reach
the true optimum 1.016 (the weighted optimum, computed with proxsuite, is daqp's point
to 1e-9); the Jacobian's rows have norms 0.8 to 1.7. So the call is made on
y = [x; r_1; ...; r_K] with the hard equalities A_k x - r_k = b_k in the first group
and level k as the unit rows r_k = 0: the violation daqp minimises is then exactly
||r_k||^2 = ||A_k x - b_k||^2, and the result is the sequential backends' to about 1e-8
(tests/test_hierarchy.py, tests/test_backends.py). The regularisation also weighs the
r_k, by 1e-10: far below every level.

The stacked arrays keep their constant blocks (the -I and I columns of r, the senses,
the Hessian, the break points) per problem shape; a tick copies in A_k, b_k, G, h and
the bounds.
"""

from __future__ import annotations

import daqp
import numpy as np

from wmm_qp.errors import SolverError
from wmm_qp.qp.backend import QpBackend, checked
from wmm_qp.qp.problem import HardConstraints, LeastSquaresLevel, QpProblem

_BIG = 1e30  # daqp's infinity
_OK = (1, 2)  # optimal; optimal with soft constraints relaxed
_EQUALITY = 5  # daqp's sense flag of an equality row
_MAX_SHAPES = 64


class _Stacked:
    """daqp's arrays for one shape: n variables, m_g rows of G, levels of m_k rows."""

    def __init__(self, n: int, m_g: int, sizes: tuple[int, ...], regularisation: float):
        m_lev = sum(sizes)
        self.n, self.m_g, self.sizes = n, m_g, sizes
        self.n_y = n + m_lev  # x and the residuals r_k
        m_hard = m_g + m_lev
        self.A = np.zeros((m_hard + m_lev, self.n_y))
        self.bu = np.zeros(self.n_y + m_hard + m_lev)
        self.bl = np.zeros_like(self.bu)
        self.sense = np.zeros(self.bu.shape[0], dtype=np.int32)
        self.bu[n : self.n_y], self.bl[n : self.n_y] = _BIG, -_BIG  # r is free
        self.bl[self.n_y : self.n_y + m_g] = -_BIG  # G x <= h
        self.sense[self.n_y + m_g : self.n_y + m_hard] = _EQUALITY
        breaks = [self.n_y + m_hard]
        row, col = m_g, n
        for m in sizes:
            eye = np.eye(m)
            self.A[row : row + m, col : col + m] = -eye  # A_k x - r_k = b_k (hard)
            self.A[m_lev + row : m_lev + row + m, col : col + m] = eye  # r_k = 0 (level k)
            breaks.append(breaks[-1] + m)
            row += m
            col += m
        self.breaks = np.asarray(breaks, dtype=np.int32)
        self.H = regularisation * np.eye(self.n_y)
        self.f = np.zeros(self.n_y)

    def fill(self, levels: list[LeastSquaresLevel], hard: HardConstraints) -> None:
        n, m_g, n_y = self.n, self.m_g, self.n_y
        A, bu, bl = self.A, self.bu, self.bl
        if hard.ub is None:
            bu[:n] = _BIG
        else:
            np.minimum(hard.ub, _BIG, out=bu[:n])
        if hard.lb is None:
            bl[:n] = -_BIG
        else:
            np.maximum(hard.lb, -_BIG, out=bl[:n])
        if m_g:
            A[:m_g, :n] = hard.G
            np.minimum(hard.h, _BIG, out=bu[n_y : n_y + m_g])
        row = m_g
        for level in levels:
            m = level.A.shape[0]
            A[row : row + m, :n] = level.A
            bu[n_y + row : n_y + row + m] = level.b
            bl[n_y + row : n_y + row + m] = level.b
            row += m


class DaqpHierarchicalBackend(QpBackend):
    """daqp called directly: single QPs and the hierarchical solve with break points
    (each level as residual variables, so that its least squares is unweighted)."""

    name = "daqp-hier"

    def __init__(self, rho_soft: float = 1e-9) -> None:
        self.rho_soft = rho_soft
        self._stacked: dict[tuple, _Stacked] = {}

    def solve(self, problem: QpProblem, slot: str = "") -> np.ndarray:
        n = problem.n
        rows, upper, lower, sense = [], [], [], []
        lb = np.full(n, -_BIG) if problem.lb is None else np.maximum(problem.lb, -_BIG)
        ub = np.full(n, _BIG) if problem.ub is None else np.minimum(problem.ub, _BIG)
        if problem.G is not None:
            rows.append(problem.G)
            upper.append(np.minimum(problem.h, _BIG))
            lower.append(np.full(problem.G.shape[0], -_BIG))
            sense.append(np.zeros(problem.G.shape[0], dtype=np.int32))
        if problem.A is not None:
            rows.append(problem.A)
            upper.append(problem.b)
            lower.append(problem.b)
            sense.append(np.full(problem.A.shape[0], _EQUALITY, dtype=np.int32))
        A = np.vstack(rows) if rows else np.zeros((0, n))
        bu = np.concatenate([ub, *upper])
        bl = np.concatenate([lb, *lower])
        s = np.concatenate([np.zeros(n, dtype=np.int32), *sense])
        return self._call(problem.P, problem.c, A, bu, bl, s, None)

    def solve_hierarchy(
        self,
        levels: list[LeastSquaresLevel],
        hard: HardConstraints,
        regularisation: float,
    ) -> list[np.ndarray]:
        n = levels[0].A.shape[1]
        m_g = 0 if hard.G is None else hard.G.shape[0]
        sizes = tuple(level.A.shape[0] for level in levels)
        key = (n, m_g, sizes, regularisation)
        st = self._stacked.get(key)
        if st is None:
            if len(self._stacked) >= _MAX_SHAPES:  # the headroom level's rows vary
                self._stacked.clear()
            st = self._stacked[key] = _Stacked(n, m_g, sizes, regularisation)
        st.fill(levels, hard)
        y = self._call(st.H, st.f, st.A, st.bu, st.bl, st.sense, st.breaks)
        x = y[:n].copy()
        # one call gives the final point only; it is also each level's optimum point
        return [x] * len(levels)

    def _call(self, H, f, A, bu, bl, sense, breaks) -> np.ndarray:
        kwargs = {"rho_soft": self.rho_soft}
        if breaks is not None:
            kwargs["break_points"] = breaks
        try:
            x, _, flag, _ = daqp.solve(H, f, A, bu, bl, sense, **kwargs)
        except Exception as exc:
            raise SolverError(f"{self.name}: {exc}") from exc
        if flag not in _OK:
            raise SolverError(f"{self.name}: exit flag {flag}")
        return checked(np.array(x), self.name)
