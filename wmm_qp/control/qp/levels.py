"""The sequential formulation of a lexicographic hierarchy: one well-conditioned QP per
level, on any backend's ``solve``.

Level k minimises ||A_k x - b_k||^2 within the hard bounds over the x that keep every
level above at its optimum. A least-squares level's optimal set is the feasible x with
A_j x = A_j x*_j, so level k is solved in the free directions of the levels above:
x = x_(k-1) + N z, N an orthonormal basis of the null space of [A_1; ...; A_(k-1)] (their
SVD: dependent rows, a singular Jacobian, cost nothing); the box becomes rows on z,
relaxed by at most the previous solve's tolerance so that z = 0 stays feasible. Level 1
is solved in x itself (N = I, the box as a box). In z a level reads

    min ||M z - r||^2,   M = A_k N,   r = b_k - A_k x_(k-1),

and is solved in one of three ways (:func:`least_squares`), none with a nearly singular
Hessian (J^T J + 1e-10 I, condition 1e10, is what made solvers report no solution on
feasible problems):

1. **met exactly**, when M has full row rank (every row can be met: the end effector's
   twist away from a singularity): ``min ||z||^2`` s.t. ``|M z - r| <= t`` row by row
   (t = 1e-9 (1 + ||r||_inf)) and the bounds. The Hessian is I. If it is feasible, the
   level's optimum is 0 (to t) and this point is one of its minimisers. If the solver
   finds it infeasible, the bounds keep the level from being met: that is the
   independent check behind ``primary_stuck`` (the controller calls the first level stuck
   only past ``stuck_tol``, which a met level never is);
2. **well conditioned**: M has full column rank with sigma_min^2 >= 1e-4 sigma_max^2
   (FEAE's level, full rank): one QP, P = M^T M + regularisation I;
3. **proximal point** otherwise (more free directions than independent rows, the bounds
   active): z_(j+1) = argmin ||M z - r||^2 + mu_j ||z - z_j||^2 within the bounds,
   z_0 = 0, mu_j = max(1e-4 x 0.01^j, 1e-9) sigma_max(M)^2 + regularisation. The first
   QP has condition <= 1e4 and is solved from nothing; each later one starts next to
   its answer. The iterates converge to a minimiser of the level itself (a direction of
   singular value sigma by a factor mu_j / (sigma^2 + mu_j) per step; the directions M
   does not see stay at z_0's). Stops when a step moves z by at most 1e-8 (rad/s), or,
   once mu is at its floor, when a step lowers the objective by at most 1e-12 of it
   (the steps left only drift along directions M barely sees: on `three_level_stack`
   the third level's objective was converged to 1e-14 after six QPs while the iterate
   crept by 6e-7 per step up to the cap, 32 QPs a tick on a fifth of its ticks; now at
   most 6); at
   most 30 QPs; a later QP that fails ends it at the last iterate (feasible: a QP's
   solution). A constant mu converges too slowly in the weak directions (a residual
   0.6% above the optimum on a stuck tick at 1e-4), and a small first mu is fragile (at
   1e-7 sigma_max^2, condition 1e7, daqp called a feasible level 1 infeasible where
   recovery had left a sliver of room between pairs of opposite rows: 24 fallbacks on
   the q0 -> q_feae trajectory of benchmarks/qp_levels.py; none from 1e-5 up).
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.linalg.lapack import dgesdd as _gesdd

from wmm_qp.compiled import F8, MA, OM, OV, RV, M, V, kernel
from wmm_qp.control.qp.problem import HardConstraints, LeastSquaresLevel, QpProblem
from wmm_qp.errors import LevelFailedError, SolverError

EXACT_TOL = 1e-9  # a met row: |m z - r| <= EXACT_TOL (1 + ||r||_inf)
_RANK_RTOL = 1e-9  # singular values below this x the largest are zero
WELL_CONDITIONED = 1e-4  # sigma_min^2 / sigma_max^2 above which one plain QP is solved
_PROX_REL = 1e-4  # mu / sigma_max^2 of the first proximal iteration,
_PROX_SHRINK = 0.01  # shrunk by this each iteration
_PROX_MIN = 1e-9  # down to this
_STEP_TOL = 1e-8  # rad/s: a proximal step this small has converged
_OBJ_RTOL = 1e-12  # at the floor of mu: a step that lowers ||M z - r||^2 by less has converged
_MAX_PROX = 30


def solve_sequential(
    backend, levels: list[LeastSquaresLevel], hard: HardConstraints, regularisation: float
) -> list[np.ndarray]:
    """The solution after each level (module docstring); LevelFailedError with the levels
    above if a lower level fails, SolverError if the first does.

    One SVD per level with a level below it: that of the levels above the next one gives
    both the next level's free directions and, for level 1, its own rank."""
    solutions: list[np.ndarray] = []
    x = None
    N = s = None
    for k, level in enumerate(levels):
        slot = f"level{k + 1}"
        if k + 1 < len(levels):
            above = level.A if k == 0 else np.vstack([lv.A for lv in levels[: k + 1]])
            N_next, s = _null_space(above)
        try:
            if k == 0:
                x = least_squares(backend, level.A, level.b, hard, regularisation, slot, s)
            elif N.shape[1]:
                M, r, G_z, h_z = _on_free_directions(N, x, level.A, level.b, hard.G, hard.h,
                                                     hard.lb, hard.ub)  # fmt: skip
                z = least_squares(backend, M, r, _hard(G_z, h_z), regularisation, slot)
                x = x + N @ z
        except SolverError as exc:
            if not solutions:
                raise
            raise LevelFailedError(f"{exc} (level {k + 1})", solutions) from exc
        solutions.append(x)
        if k + 1 < len(levels):
            N = N_next
    return solutions


def least_squares(
    backend, M: np.ndarray, r: np.ndarray, hard: HardConstraints, regularisation: float,
    slot: str = "", s: np.ndarray | None = None,
) -> np.ndarray:  # fmt: skip
    """A minimiser of ||M z - r||^2 within ``hard`` (the three ways of the module
    docstring); SolverError if the backend fails. ``s``: M's singular values, if the
    caller has them (descending)."""
    m, p = M.shape
    if s is None:
        s = _singular_values(M)
    if not s.size or s[0] == 0.0:  # no row sees z: every feasible z is optimal
        return backend.solve(_problem(np.eye(p), np.zeros(p), hard), slot=slot)
    rank = int(np.count_nonzero(s > _RANK_RTOL * s[0]))
    if rank == m:
        G_met, h_met = _met_rows(hard.G, hard.h, M, r)
        met = QpProblem(np.eye(p), np.zeros(p), G_met, h_met, None, None, hard.lb, hard.ub)
        try:
            return backend.solve(met, slot=slot + "-met")
        except SolverError:
            pass  # the bounds keep the level from being met: its least squares
    if rank == p and s[-1] ** 2 >= WELL_CONDITIONED * s[0] ** 2:
        P, c = _normal_equations(M, r, regularisation)
        return backend.solve(_problem(P, c, hard), slot=slot)
    P, c = _normal_equations(M, r, 0.0)  # M^T M: the proximal Hessians add their own mu
    z = None
    for j in range(_MAX_PROX):
        mu_is_floor = _PROX_REL * _PROX_SHRINK**j <= _PROX_MIN
        mu = max(_PROX_REL * _PROX_SHRINK**j, _PROX_MIN) * s[0] ** 2 + regularisation
        centre = np.zeros(p) if z is None else z
        try:
            z_next = backend.solve(_problem(*_proximal(P, c, mu, centre), hard), slot=slot)
        except SolverError:
            if z is None:
                raise
            return z  # a later, less damped QP failed: the last iterate is feasible
        if z is not None:
            if _max_step(z_next, z) <= _STEP_TOL:
                return z_next
            # at the floor of mu the steps only move directions M barely sees: once the
            # level's objective has stopped falling, they do not change the level
            f, f_next = _objective(M, r, z), _objective(M, r, z_next)
            if mu_is_floor and f - f_next <= _OBJ_RTOL * (1.0 + f_next):
                return z_next
        z = z_next
    return z


@kernel((M, V, RV))
def _objective(M, r, z):  # pragma: no cover - compiled
    """||M z - r||^2."""
    f = 0.0
    for i in range(M.shape[0]):
        e = -r[i]
        for j in range(z.size):
            e += M[i, j] * z[j]
        f += e * e
    return f


@kernel((M, V, F8, RV))
def _proximal(P, c, mu, centre):  # pragma: no cover - compiled
    """(P + mu I, c - mu centre): a proximal step's Hessian and linear term."""
    P_mu = P.copy()
    c_mu = np.empty(c.size)
    for i in range(c.size):
        P_mu[i, i] += mu
        c_mu[i] = c[i] - mu * centre[i]
    return P_mu, c_mu


@kernel((RV, RV))
def _max_step(z_next, z):  # pragma: no cover - compiled
    """max_i |z_next_i - z_i|."""
    worst = 0.0
    for i in range(z.size):
        worst = max(worst, abs(z_next[i] - z[i]))
    return worst


def _problem(P, c, hard: HardConstraints) -> QpProblem:
    return QpProblem(P, c, hard.G, hard.h, None, None, hard.lb, hard.ub)


@kernel((OM, OV, M, V))
def _met_rows(G, h, M, r):  # pragma: no cover - compiled
    """The met-exactly QP's rows: [G; M; -M] z <= [h; r + t; t - r], t = EXACT_TOL (1 +
    ||r||_inf) (G, h: None or no rows for none)."""
    m, p = M.shape
    m_g = 0 if G is None else G.shape[0]
    t = 0.0
    for i in range(m):
        t = max(t, abs(r[i]))
    t = EXACT_TOL * (1.0 + t)
    G_met = np.empty((m_g + 2 * m, p))
    h_met = np.empty(m_g + 2 * m)
    if G is not None:
        G_met[:m_g] = G
        h_met[:m_g] = h
    for i in range(m):
        G_met[m_g + i] = M[i]
        G_met[m_g + m + i] = -M[i]
        h_met[m_g + i] = r[i] + t
        h_met[m_g + m + i] = t - r[i]
    return G_met, h_met


@numba.njit(cache=True)
def normal_equations_into(M, r, mu, P, c) -> None:  # pragma: no cover - compiled
    """P = M^T M + mu I, c = -M^T r into P, c: ||M z - r||^2 + mu ||z||^2 as
    1/2 z^T P z + c^T z (halved, less its constant), P exactly symmetric."""
    m, p = M.shape
    for i in range(p):
        for j in range(i, p):
            v = 0.0
            for k in range(m):
                v += M[k, i] * M[k, j]
            P[i, j] = v
            P[j, i] = v
        P[i, i] += mu
        v = 0.0
        for k in range(m):
            v += M[k, i] * r[k]
        c[i] = -v


@kernel((M, V, F8))
def _normal_equations(M, r, mu):  # pragma: no cover - compiled
    """(P, c) of :func:`normal_equations_into`, new arrays."""
    p = M.shape[1]
    P, c = np.empty((p, p)), np.empty(p)
    normal_equations_into(M, r, mu, P, c)
    return P, c


def rows_on(N: np.ndarray, x0: np.ndarray, hard: HardConstraints) -> HardConstraints:
    """The hard constraints on z for x = x0 + N z: G N z <= h - G x0 and the box as rows
    (N_i z <= ub_i - x0_i, -N_i z <= x0_i - lb_i for the finite bounds), each right side
    at least 0 (z = 0 feasible even where x0 is out by a solver's tolerance)."""
    _, _, G_z, h_z = _on_free_directions(N, x0, N[:0], x0[:0], hard.G, hard.h, hard.lb, hard.ub)
    return _hard(G_z, h_z)


def _hard(G: np.ndarray, h: np.ndarray) -> HardConstraints:
    """Rows as hard constraints (none at all for no rows)."""
    return HardConstraints(G, h) if h.size else HardConstraints()


@numba.njit(cache=True)
def _row_on(a, N, x0, rhs, out, out_rhs, i):  # pragma: no cover - compiled
    """out = a N, out_rhs[i] = rhs - a x0."""
    n, p = N.shape
    v = 0.0
    for j in range(n):
        v += a[j] * x0[j]
        for c in range(p):
            out[c] += a[j] * N[j, c]
    out_rhs[i] = rhs - v


@kernel((MA, RV, M, V, OM, OV, OV, OV))
def _on_free_directions(N, x0, A, b, G, h, lb, ub):  # pragma: no cover - compiled
    """A level and the hard constraints in z, x = x0 + N z, in one compiled call:
    M = A N, r = b - A x0, and rows_on's (G_z, h_z)."""
    n, p = N.shape
    M = np.zeros((A.shape[0], p))
    r = np.empty(A.shape[0])
    for i in range(A.shape[0]):
        _row_on(A[i], N, x0, b[i], M[i], r, i)
    m_g = 0 if G is None else G.shape[0]
    m_u = 0 if ub is None else int(np.isfinite(ub).sum())
    m_l = 0 if lb is None else int(np.isfinite(lb).sum())
    G_z = np.zeros((m_g + m_u + m_l, p))
    h_z = np.empty(m_g + m_u + m_l)
    if G is not None:
        for i in range(m_g):
            _row_on(G[i], N, x0, h[i], G_z[i], h_z, i)
    row = m_g
    if ub is not None:
        for j in range(n):
            if np.isfinite(ub[j]):
                G_z[row] = N[j]
                h_z[row] = ub[j] - x0[j]
                row += 1
    if lb is not None:
        for j in range(n):
            if np.isfinite(lb[j]):
                G_z[row] = -N[j]
                h_z[row] = x0[j] - lb[j]
                row += 1
    for i in range(h_z.size):
        h_z[i] = max(h_z[i], 0.0)
    return M, r, G_z, h_z


def _null_space(A: np.ndarray, rtol: float = _RANK_RTOL) -> tuple[np.ndarray, np.ndarray]:
    """(an orthonormal basis (n x p) of A's null space: the directions that change no
    A x, for the singular values above rtol x the largest; A's singular values,
    descending), from one SVD."""
    return _null_space_svd(np.ascontiguousarray(A, dtype=np.float64), rtol)


@kernel((M, F8))
def _null_space_svd(A, rtol):  # pragma: no cover - compiled
    """The SVD A = U S V^T (LAPACK's gesdd, no numpy wrapper around it): (the rows of
    V^T past A's rank, transposed and copied; S)."""
    _, s, vt = np.linalg.svd(A)
    rank = 0
    if s.size and s[0] > 0.0:
        for v in s:
            if v > rtol * s[0]:
                rank += 1
    return vt[rank:].T.copy(), s


def _singular_values(M: np.ndarray) -> np.ndarray:
    """M's singular values, descending (LAPACK's gesdd without U and V, called directly:
    numpy's svd wraps the same call in more Python than it costs)."""
    if not M.size:
        return np.zeros(0)
    _, s, _, info = _gesdd(M, compute_uv=0)
    if info:
        raise np.linalg.LinAlgError("SVD did not converge")
    return s


@kernel((M, V, RV, F8))
def rows_met(A, b, x, rtol):  # pragma: no cover - compiled
    """max_i |a_i x - b_i| <= rtol (1 + max_i |b_i|), in one compiled pass."""
    worst, scale = 0.0, 0.0
    for i in range(A.shape[0]):
        e = -b[i]
        for j in range(x.shape[0]):
            e += A[i, j] * x[j]
        worst = max(worst, abs(e))
        scale = max(scale, abs(b[i]))
    return worst <= rtol * (1.0 + scale)
