"""Direct path: daqp's prioritised solve, the whole hierarchy in one call.

``daqp.solve`` with ``break_points`` treats its constraint list as priority groups:
the first group (simple bounds, then G x <= h) is kept, each following group (a
level's A_k x = b_k) is met as well as the groups above allow, in the least-squares
sense; the Hessian term (here regularisation * I) is the lowest priority. A single
QP goes to plain ``daqp.solve`` (daqp-direct's). Where the call fails (exit flag 3, a
lower level's least-distance solve failed; any other flag), breaks the hard bounds, or
leaves the first level unmet, the tick is solved by the sequential formulation
(:mod:`wmm_qp.control.qp.levels`) instead: on the q0 -> q_feae trajectory of
benchmarks/qp_levels.py the call alone gave 291 fallbacks and 184 ``secondary_failed``
ticks in 3100, with the fallback none of either.

daqp normalises every constraint row (its least-distance form divides row i by its
norm), so a soft group on its own minimises sum_i ((a_i x - b_i) / ||a_i||)^2, a
row-weighted least squares: not the level's ||A x - b||^2 when its rows have different
norms (the Jacobian's rows have norms 0.8 to 1.7; a weighted level's objectives differ by
their weights). So each level is handed over as U A x = U b with an orthogonal U chosen
so that every row of U A has the same norm (:func:`equal_norm_rows`): ||U (A x - b)|| =
||A x - b|| for any x, and the normalisation is then one common factor. Measured: the
speed-capped level-1 case of tests/test_hierarchy.py reaches the sequential optimum
with it (1.056 without, 1.016 with and with the sequential QPs).

A lowest level of full column rank and condition <= 1e4 (FEAE's, with or without the
headroom rows) is not a group but the call's cost, H = A^T A + regularisation I, f = -A^T b
(daqp's cost is its lowest priority, and a strictly convex one leaves no freedom for the
regularisation): as a group of 10 to 12 soft rows on the 4 directions level 1 leaves, it
made the least-distance solve fail (exit flag 3) on 191 of the 2000 bench ticks, which then
cost the sequential fallback (4x the solve); as the cost, none (3 stuck ticks fall back:
level 1 unmet). Its point differs from the soft group's by what both differ from the
sequential levels' (1e-7 median, 6e-5 at most, relative, against 8e-5 for the group).

A residual-variable reformulation (y = [x; r_k], A_k x - r_k = b_k hard, r_k = 0 as
unit-row levels) was tried and not kept: daqp returned exit flag 3 ("a lower level's
least-distance solve failed, the previous level's point restored", src/hierarchical.c)
on 29 of 32 two-level bench ticks at rho_soft = 1e-9. At daqp's default rho_soft = 1e-6
it kept a level-1 residual of 1e-3 where 0 is reachable: daqp relaxes a level by its
multipliers times rho_soft, a penalty, so rho_soft stays 1e-9.
"""

from __future__ import annotations

import math

import numpy as np

from wmm_qp.compiled import F8, I8, OM, OV, RV, M, V, kernel
from wmm_qp.control.qp.daqp_direct import BIG, MAX_SHAPES, OPTIMAL, DaqpDirectBackend, put_hard
from wmm_qp.control.qp.levels import (
    WELL_CONDITIONED,
    normal_equations_into,
    rows_met,
    solve_sequential,
)
from wmm_qp.control.qp.problem import HardConstraints, LeastSquaresLevel, inequality_violation

_HARD_TOL = 1e-6
_MET_RTOL = 1e-6  # the first level counts as met by the prioritised call to this


def equal_norm_rows(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(U A, U b) with U orthogonal and every row of U A of the same norm.

    Givens rotations on pairs of rows (Bendel and Mickey's construction): with d_i the
    squared row norms and t their mean, rotate a row below t with one above it by the
    angle that brings the first to t exactly (the pair's total is kept); that row is
    then done. m - 1 rotations at most for m rows (compiled: a few microseconds)."""
    A2 = np.array(A, dtype=np.float64, order="C")
    b2 = np.array(b, dtype=np.float64)
    if A2.shape[0] > 1:
        _equalize(A2, b2)
    return A2, b2


@kernel((M, V))
def _equalize(A: np.ndarray, b: np.ndarray) -> None:  # pragma: no cover - compiled
    m, n = A.shape
    d = np.empty(m)
    for i in range(m):
        d[i] = A[i] @ A[i]
    target = d.sum() / m
    if target == 0.0:
        return
    done = np.zeros(m, dtype=np.bool_)
    tol = 1e-12 * target
    for _ in range(m - 1):
        lo, hi = -1, -1
        for i in range(m):
            if not done[i]:
                if lo < 0 or d[i] < d[lo]:
                    lo = i
                if hi < 0 or d[i] > d[hi]:
                    hi = i
        if d[hi] - target <= tol:
            return
        # |c a_lo + s a_hi|^2 = t: (d_hi - t) r^2 + 2 m_lh r + (d_lo - t) = 0, r = s / c;
        # the root of smaller magnitude, in the form without cancellation
        m_lh = A[lo] @ A[hi]
        qa, qc = d[hi] - target, d[lo] - target
        root = math.sqrt(m_lh * m_lh - qa * qc)
        r = -qc / (m_lh + (root if m_lh >= 0.0 else -root))
        c = 1.0 / math.sqrt(1.0 + r * r)
        s = r * c
        for k in range(n):
            x, y = A[lo, k], A[hi, k]
            A[lo, k], A[hi, k] = c * x + s * y, c * y - s * x
        x, y = b[lo], b[hi]
        b[lo], b[hi] = c * x + s * y, c * y - s * x
        d[hi] = d[lo] + d[hi] - target
        d[lo] = target
        done[lo] = True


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
        self.bl[n : n + m_g] = -BIG
        self.sense = np.zeros(n + m, dtype=np.int32)
        self.breaks = np.cumsum([n + m_g, *sizes]).astype(np.int32)
        self.H = regularisation * np.eye(n)
        self.f = np.zeros(n)

    def fill(self, levels: list[LeastSquaresLevel], hard: HardConstraints) -> None:
        A, bu, bl = self.A, self.bu, self.bl
        put_hard(A, bu, bl, hard.G, hard.h, hard.lb, hard.ub)
        row = self.m_g
        for level in levels:
            _put_level(A, bu, bl, self.n + row, row, level.A, level.b)
            row += level.A.shape[0]


@kernel((M, V, V, I8, I8, M, V))
def _put_level(A, bu, bl, at_b, at_a, A_k, b_k):  # pragma: no cover - compiled
    """A level's rows into daqp's arrays, rotated to equal norms (U A_k, U b_k)."""
    m = A_k.shape[0]
    A_dst, b_dst = A[at_a : at_a + m], bu[at_b : at_b + m]
    A_dst[:] = A_k
    b_dst[:] = b_k
    if m > 1:
        _equalize(A_dst, b_dst)
    bl[at_b : at_b + m] = b_dst


@kernel((RV, OM, OV, OV, OV, M, V))
def _accepted(x, G, h, lb, ub, A_1, b_1):  # pragma: no cover - compiled
    """Whether the prioritised call's x is finite, inside the hard constraints (to
    _HARD_TOL, :meth:`HardConstraints.violation`) and meets the first level (to
    _MET_RTOL, :func:`~wmm_qp.control.qp.levels.rows_met`): one compiled call."""
    for v in x:
        if not math.isfinite(v):
            return False
    return inequality_violation(G, h, lb, ub, x) <= _HARD_TOL and rows_met(A_1, b_1, x, _MET_RTOL)


class DaqpHierarchicalBackend(DaqpDirectBackend):
    """daqp called directly: the hierarchical solve with break points (single QPs and the
    fallback: daqp-direct's sequential levels)."""

    name = "daqp-hier"

    def __init__(self, primal_tol: float = 1e-9, rho_soft: float = 1e-9) -> None:
        super().__init__(primal_tol, rho_soft)
        self._stacked: dict[tuple, _Stacked] = {}
        self._cost: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # (H, f) per n
        self.sequential_ticks = 0  # hierarchies re-solved sequentially (diagnostics)

    def solve_hierarchy(
        self,
        levels: list[LeastSquaresLevel],
        hard: HardConstraints,
        regularisation: float,
    ) -> list[np.ndarray]:
        """One prioritised call; the sequential formulation instead where that call fails
        (a lower level's least-distance solve, exit flag 3, or any other failure) or
        leaves the first level unmet (then the sequential one either meets it or confirms
        that the bounds forbid it).

        In a two-level hierarchy, a second level of full column rank and condition <= 1e4
        (sigma_min^2 >= WELL_CONDITIONED sigma_max^2: FEAE's, also with the headroom rows)
        is the call's cost, H = A^T A + regularisation I, f = -A^T b, instead of a group
        of soft rows: daqp's cost is its lowest priority, and a strictly convex one has no
        freedom left for the regularisation to pick from, so with the first level met
        (which the check requires) the point is the same lexicographic optimum. Not with
        more levels: a middle level that cannot be met is then traded against the cost
        (its objective up to 25% above the sequential optimum on random three-level
        problems). As a group of 10 to 12 soft rows on the 4 directions level
        1 leaves, that level made daqp's least-distance solve fail (exit flag 3) on 191 of
        the 2000 bench ticks (the sequential fallback then, 4x the tick's solve); as the
        cost, on none (the 3 left are stuck ticks, level 1 unmet)."""
        n = levels[0].A.shape[1]
        m_g = 0 if hard.G is None else hard.G.shape[0]
        last = levels[-1]
        cost = self._cost.get(n)
        if cost is None:
            cost = self._cost[n] = (np.empty((n, n)), np.empty(n))
        # two levels only: above a cost, daqp keeps a met first level exactly (the check
        # below), but trades an unmet middle level against the cost
        as_cost = len(levels) == 2 and _put_cost(last.A, last.b, regularisation, *cost)
        groups = levels[:-1] if as_cost else levels
        sizes = tuple(level.A.shape[0] for level in groups)
        key = (n, m_g, sizes, regularisation)
        st = self._stacked.get(key)
        if st is None:
            if len(self._stacked) >= MAX_SHAPES:  # the headroom level's rows vary
                self._stacked.clear()
            st = self._stacked[key] = _Stacked(n, m_g, sizes, regularisation)
        st.fill(groups, hard)
        H, f = cost if as_cost else (st.H, st.f)
        x, flag = self.call(H, f, st.A, st.bu, st.bl, st.sense, break_points=st.breaks)
        first = levels[0]
        if flag in OPTIMAL and _accepted(x, hard.G, hard.h, hard.lb, hard.ub, first.A, first.b):
            # one call gives the final point only; it is also each level's optimum point
            return [x] * len(levels)
        self.sequential_ticks += 1
        return solve_sequential(self, levels, hard, regularisation)


@kernel((M, V, F8, M, V))
def _put_cost(A, b, regularisation, H, f):  # pragma: no cover - compiled
    """H = A^T A + regularisation I, f = -A^T b (||A x - b||^2 halved, less its constant)
    when A^T A's eigenvalues are within a factor 1 / WELL_CONDITIONED of each other
    (True); False (H, f unspecified) otherwise."""
    m, n = A.shape
    if m < n:
        return False
    normal_equations_into(A, b, 0.0, H, f)
    lam = np.linalg.eigvalsh(H)
    if not lam[0] >= WELL_CONDITIONED * lam[-1] > 0.0:
        return False
    for i in range(n):
        H[i, i] += regularisation
    return True
