"""Direct path: daqp's prioritised solve, the whole hierarchy in one call.

``daqp.solve`` with ``break_points`` treats its constraint list as priority groups:
the first group (simple bounds, then G x <= h) is kept, each following group (a
level's A_k x = b_k) is met as well as the groups above allow, in the least-squares
sense; the Hessian term (here regularisation * I) is the lowest priority. A single
QP goes to plain ``daqp.solve``.

Not strictly lexicographic when rows of a level have different norms: that is daqp's
behaviour, not our call. daqp normalises every constraint row (its least-distance form
divides row i by its norm), so a soft group minimises sum_i ((a_i x - b_i) / ||a_i||)^2,
a row-weighted least squares. Measured (2026-12-15): on the speed-capped case of
tests/test_backends.py the end-effector level reaches 1.056 where the sequential QPs
reach the optimum 1.016, and daqp's point is the weighted optimum (computed with
proxsuite on the rows divided by their norms) to 1e-9; the Jacobian's rows have norms
0.8 to 1.7. With no bound active both optima are J x = dx_r, so the difference shows
only when a level cannot be met. A reformulation was tried and not kept: residual
variables y = [x; r_k] with A_k x - r_k = b_k hard and r_k = 0 as the (unit-row) levels
gives the sequential optimum on that case, but in the bench's loop daqp returned exit
flag 3 on 29 of 32 two-level ticks at rho_soft = 1e-9 (50 to 100 iterations instead of
8). Flag 3 is daqp's "a lower level's least-distance solve failed, the previous level's
point restored" (src/hierarchical.c, daqp_hiqp), i.e. level 2 lost: not a success. At
daqp's default rho_soft = 1e-6 it kept a level-1 residual of 1e-3 where 0 is reachable:
daqp_hiqp relaxes a level by its multipliers times rho_soft, a penalty, not an exact
least-squares level.
"""

from __future__ import annotations

import daqp
import numpy as np

from wmm_qp.control.qp.backend import QpBackend, checked
from wmm_qp.control.qp.problem import HardConstraints, LeastSquaresLevel, QpProblem
from wmm_qp.errors import SolverError

_BIG = 1e30
_OK = (1, 2)  # optimal; optimal with soft constraints relaxed
_MAX_SHAPES = 64


class _Stacked:
    """daqp's arrays for one shape (n variables, m_g rows of G, levels of m_k rows):
    A = [G; A_1; ...], bu = [ub; h; b_1; ...], bl = [lb; -inf; b_1; ...], built once;
    a call copies the tick's numbers in (the same arrays np.vstack would give)."""

    def __init__(self, n: int, m_g: int, sizes: tuple[int, ...], regularisation: float):
        self.n, self.m_g = n, m_g
        m = m_g + sum(sizes)
        self.A = np.zeros((m, n))
        self.bu = np.zeros(n + m)
        self.bl = np.zeros(n + m)
        self.bl[n : n + m_g] = -_BIG
        self.sense = np.zeros(n + m, dtype=np.int32)
        self.breaks = np.cumsum([n + m_g, *sizes]).astype(np.int32)
        self.H = regularisation * np.eye(n)
        self.f = np.zeros(n)

    def fill(self, levels: list[LeastSquaresLevel], hard: HardConstraints) -> None:
        n, m_g, A, bu, bl = self.n, self.m_g, self.A, self.bu, self.bl
        if hard.ub is None:
            bu[:n] = _BIG
        else:
            np.minimum(hard.ub, _BIG, out=bu[:n])
        if hard.lb is None:
            bl[:n] = -_BIG
        else:
            np.maximum(hard.lb, -_BIG, out=bl[:n])
        if m_g:
            A[:m_g] = hard.G
            np.minimum(hard.h, _BIG, out=bu[n : n + m_g])
        row = m_g
        for level in levels:
            m = level.A.shape[0]
            A[row : row + m] = level.A
            bu[n + row : n + row + m] = level.b
            bl[n + row : n + row + m] = level.b
            row += m


class _Single:
    """daqp's arrays for one QP shape (n variables, m_g rows of G, m_a of A): A = [G; A],
    bu = [ub; h; b], bl = [lb; -inf; b], sense 0 on the bounds and G, 5 (equality) on A;
    built once, a call copies the problem's numbers in (np.vstack's arrays)."""

    def __init__(self, n: int, m_g: int, m_a: int) -> None:
        self.n, self.m_g = n, m_g
        self.A = np.zeros((m_g + m_a, n))
        self.bu = np.zeros(n + m_g + m_a)
        self.bl = np.zeros(n + m_g + m_a)
        self.bl[n : n + m_g] = -_BIG
        self.sense = np.zeros(n + m_g + m_a, dtype=np.int32)
        self.sense[n + m_g :] = 5

    def fill(self, problem: QpProblem) -> None:
        n, m_g, A, bu, bl = self.n, self.m_g, self.A, self.bu, self.bl
        if problem.lb is None:
            bl[:n] = -_BIG
        else:
            np.maximum(problem.lb, -_BIG, out=bl[:n])
        if problem.ub is None:
            bu[:n] = _BIG
        else:
            np.minimum(problem.ub, _BIG, out=bu[:n])
        if m_g:
            A[:m_g] = problem.G
            np.minimum(problem.h, _BIG, out=bu[n : n + m_g])
        if problem.A is not None and problem.A.shape[0]:
            A[m_g:] = problem.A
            bu[n + m_g :] = problem.b
            bl[n + m_g :] = problem.b


class DaqpHierarchicalBackend(QpBackend):
    """daqp called directly: single QPs and the hierarchical solve with break points."""

    name = "daqp-hier"

    def __init__(self, rho_soft: float = 1e-9) -> None:
        self.rho_soft = rho_soft
        self._stacked: dict[tuple, _Stacked] = {}
        self._single: dict[tuple, _Single] = {}

    def solve(self, problem: QpProblem, slot: str = "") -> np.ndarray:
        n = problem.n
        m_g = 0 if problem.G is None else problem.G.shape[0]
        m_a = 0 if problem.A is None else problem.A.shape[0]
        key = (n, m_g, m_a)
        st = self._single.get(key)
        if st is None:
            if len(self._single) >= _MAX_SHAPES:
                self._single.clear()
            st = self._single[key] = _Single(n, m_g, m_a)
        st.fill(problem)
        return self._call(problem.P, problem.c, st.A, st.bu, st.bl, st.sense, None)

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
        x = self._call(st.H, st.f, st.A, st.bu, st.bl, st.sense, st.breaks)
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
