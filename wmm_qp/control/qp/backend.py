"""The backend interface: solve one QP, or a lexicographic hierarchy of least squares."""

from __future__ import annotations

import abc

import numpy as np

from wmm_qp.control.qp.problem import HardConstraints, LeastSquaresLevel, QpProblem
from wmm_qp.errors import LevelFailedError, SolverError


class QpBackend(abc.ABC):
    """A QP solver by name. ``solve`` raises SolverError, never returns NaN."""

    name: str = ""

    @abc.abstractmethod
    def solve(self, problem: QpProblem, slot: str = "") -> np.ndarray:
        """The minimiser x of ``problem``. ``slot`` names a recurring problem of the
        same shape (e.g. "level1"), so that a backend can keep and warm-start it."""

    def solve_hierarchy(
        self,
        levels: list[LeastSquaresLevel],
        hard: HardConstraints,
        regularisation: float,
    ) -> list[np.ndarray]:
        """Lexicographic least squares: level k minimises ||A_k x - b_k||^2 +
        regularisation ||x||^2 subject to the hard constraints and to keeping every
        level above at its optimum. Returns the solution after each level.

        Default: one QP per level through ``solve``. The optimum of the levels above is
        kept as A_j x = A_j x*_(k-1) for j < k (a least-squares level's optimal set is the
        feasible x with that A_j x). The second level gets A_1 x = A_1 x*_1 as equality
        rows. A deeper level is solved in the free directions only: x = x*_(k-1) + N z,
        N an orthonormal basis of the null space of the stacked A_j (their SVD), the box
        then rows on z. That keeps the level's Hessian N^T A_k^T A_k N + regularisation I
        as well conditioned as the level itself (a solver that factors it, daqp, fails on
        A_k^T A_k + 1e-10 I where the levels above have fixed the other directions)."""
        solutions: list[np.ndarray] = []
        for k, level in enumerate(levels):
            try:
                if k < 2:
                    x = self._level(level, levels[0] if k else None, solutions, hard,
                                    regularisation, k)  # fmt: skip
                else:
                    x = self._free_level(level, levels[:k], solutions[-1], hard,
                                         regularisation, k)  # fmt: skip
            except SolverError as exc:
                if not solutions:
                    raise
                raise LevelFailedError(f"{exc} (level {k + 1})", solutions) from exc
            solutions.append(x)
        return solutions

    def _level(self, level, above, solutions, hard, regularisation, k) -> np.ndarray:
        """The first or second level: the whole x, the first level's optimum as rows."""
        n = level.A.shape[1]
        P = level.A.T @ level.A + regularisation * _eye(n)
        c = -(level.A.T @ level.b)
        A = b = None
        if above is not None:
            A, b = above.A, above.A @ solutions[-1]
        problem = QpProblem(P, c, hard.G, hard.h, A, b, hard.lb, hard.ub)
        return self.solve(problem, slot=f"level{k + 1}")

    def _free_level(self, level, above, x0, hard, regularisation, k) -> np.ndarray:
        """A deeper level in the directions the levels above leave free (docstring)."""
        N = free_directions(np.vstack([lv.A for lv in above]))
        if N.shape[1] == 0:
            return x0
        AN = level.A @ N
        P = AN.T @ AN + regularisation * _eye(N.shape[1])
        c = -(AN.T @ (level.b - level.A @ x0))
        rows, rhs = [], []
        if hard.G is not None and hard.G.shape[0]:
            rows.append(hard.G @ N)
            rhs.append(hard.h - hard.G @ x0)
        for bound, sign in ((hard.ub, 1.0), (hard.lb, -1.0)):
            if bound is not None:
                finite = np.isfinite(bound)
                rows.append(sign * N[finite])
                rhs.append(sign * (bound[finite] - x0[finite]))
        G = np.vstack(rows) if rows else None
        h = np.maximum(np.concatenate(rhs), 0.0) if rows else None  # z = 0 stays feasible
        z = self.solve(QpProblem(P, c, G, h), slot=f"level{k + 1}")
        return x0 + N @ z

    def reset(self) -> None:  # noqa: B027 - most backends keep nothing
        """Forget what was kept between calls (warm starts); the next solve starts cold."""


def free_directions(A: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """An orthonormal basis (n x p) of the null space of A (the directions that change no
    A x), for the singular values above rtol x the largest."""
    _, s, vt = np.linalg.svd(A, full_matrices=True)
    rank = int(np.count_nonzero(s > rtol * s[0])) if s.size and s[0] > 0.0 else 0
    return vt[rank:].T


_EYES: dict[int, np.ndarray] = {}


def _eye(n: int) -> np.ndarray:
    """np.eye(n), built once per n (read only)."""
    eye = _EYES.get(n)
    if eye is None:
        eye = _EYES[n] = np.eye(n)
        eye.flags.writeable = False
    return eye


def checked(x: np.ndarray | None, name: str) -> np.ndarray:
    """x as a finite float array, else SolverError."""
    if x is None:
        raise SolverError(f"{name}: no solution")
    x = np.asarray(x, dtype=float)
    if not np.isfinite(x).all():
        raise SolverError(f"{name}: non-finite solution")
    return x
