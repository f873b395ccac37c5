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

from wmm_qp.control.qp.problem import HardConstraints, LeastSquaresLevel, QpProblem
from wmm_qp.errors import LevelFailedError, SolverError

EXACT_TOL = 1e-9  # a met row: |m z - r| <= EXACT_TOL (1 + ||r||_inf)
_RANK_RTOL = 1e-9  # singular values below this x the largest are zero
_WELL_CONDITIONED = 1e-4  # sigma_min^2 / sigma_max^2 above which one plain QP is solved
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
    above if a lower level fails, SolverError if the first does."""
    solutions: list[np.ndarray] = []
    x = None
    for k, level in enumerate(levels):
        slot = f"level{k + 1}"
        try:
            if k == 0:
                x = least_squares(backend, level.A, level.b, hard, regularisation, slot)
            else:
                N = free_directions(np.vstack([lv.A for lv in levels[:k]]))
                if N.shape[1]:
                    z = least_squares(backend, level.A @ N, level.b - level.A @ x,
                                      rows_on(N, x, hard), regularisation, slot)  # fmt: skip
                    x = x + N @ z
        except SolverError as exc:
            if not solutions:
                raise
            raise LevelFailedError(f"{exc} (level {k + 1})", solutions) from exc
        solutions.append(x)
    return solutions


def least_squares(
    backend, M: np.ndarray, r: np.ndarray, hard: HardConstraints, regularisation: float,
    slot: str = "",
) -> np.ndarray:  # fmt: skip
    """A minimiser of ||M z - r||^2 within ``hard`` (the three ways of the module
    docstring); SolverError if the backend fails."""
    m, p = M.shape
    s = np.linalg.svd(M, compute_uv=False)
    if not s.size or s[0] == 0.0:  # no row sees z: every feasible z is optimal
        return backend.solve(_problem(np.eye(p), np.zeros(p), hard), slot=slot)
    rank = int(np.count_nonzero(s > _RANK_RTOL * s[0]))
    if rank == m:
        t = EXACT_TOL * (1.0 + float(np.abs(r).max()))
        met = _problem(np.eye(p), np.zeros(p), hard, np.vstack([M, -M]),
                       np.concatenate([r + t, t - r]))  # fmt: skip
        try:
            return backend.solve(met, slot=slot + "-met")
        except SolverError:
            pass  # the bounds keep the level from being met: its least squares
    P = M.T @ M
    c = -(M.T @ r)
    if rank == p and s[-1] ** 2 >= _WELL_CONDITIONED * s[0] ** 2:
        return backend.solve(_problem(P + regularisation * np.eye(p), c, hard), slot=slot)
    z = None
    for j in range(_MAX_PROX):
        mu_is_floor = _PROX_REL * _PROX_SHRINK**j <= _PROX_MIN
        mu = max(_PROX_REL * _PROX_SHRINK**j, _PROX_MIN) * s[0] ** 2 + regularisation
        centre = np.zeros(p) if z is None else z
        try:
            z_next = backend.solve(_problem(P + mu * np.eye(p), c - mu * centre, hard), slot=slot)
        except SolverError:
            if z is None:
                raise
            return z  # a later, less damped QP failed: the last iterate is feasible
        if z is not None:
            if float(np.abs(z_next - z).max()) <= _STEP_TOL:
                return z_next
            # at the floor of mu the steps only move directions M barely sees: once the
            # level's objective has stopped falling, they do not change the level
            f, f_next = _objective(M, r, z), _objective(M, r, z_next)
            if mu_is_floor and f - f_next <= _OBJ_RTOL * (1.0 + f_next):
                return z_next
        z = z_next
    return z


def _objective(M: np.ndarray, r: np.ndarray, z: np.ndarray) -> float:
    e = M @ z - r
    return float(e @ e)


def _problem(P, c, hard: HardConstraints, G_more=None, h_more=None) -> QpProblem:
    G, h = hard.G, hard.h
    if G_more is not None:
        G = G_more if G is None or not G.shape[0] else np.vstack([G, G_more])
        h = h_more if hard.h is None or not hard.h.shape[0] else np.concatenate([hard.h, h_more])
    return QpProblem(P, c, G, h, None, None, hard.lb, hard.ub)


def rows_on(N: np.ndarray, x0: np.ndarray, hard: HardConstraints) -> HardConstraints:
    """The hard constraints on z for x = x0 + N z: G N z <= h - G x0 and the box as rows,
    each right side at least 0 (z = 0 feasible even where x0 is out by a solver's
    tolerance)."""
    rows, rhs = [], []
    if hard.G is not None and hard.G.shape[0]:
        rows.append(hard.G @ N)
        rhs.append(hard.h - hard.G @ x0)
    for bound, sign in ((hard.ub, 1.0), (hard.lb, -1.0)):
        if bound is not None:
            finite = np.isfinite(bound)
            rows.append(sign * N[finite])
            rhs.append(sign * (bound[finite] - x0[finite]))
    if not rows:
        return HardConstraints()
    return HardConstraints(np.vstack(rows), np.maximum(np.concatenate(rhs), 0.0))


def free_directions(A: np.ndarray, rtol: float = _RANK_RTOL) -> np.ndarray:
    """An orthonormal basis (n x p) of the null space of A (the directions that change no
    A x), for the singular values above rtol x the largest."""
    _, s, vt = np.linalg.svd(A, full_matrices=True)
    rank = int(np.count_nonzero(s > rtol * s[0])) if s.size and s[0] > 0.0 else 0
    return vt[rank:].T


def level_met(level: LeastSquaresLevel, x: np.ndarray, rtol: float = EXACT_TOL) -> bool:
    """Whether x meets every row of ``level``: |a_i x - b_i| <= rtol (1 + ||b||_inf)."""
    return rows_met(level.A, level.b, x, rtol)


@numba.njit(cache=True)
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
