"""The backend interface: solve one QP, or a lexicographic hierarchy of least squares."""

from __future__ import annotations

import abc

import numpy as np

from wmm_qp.control.qp.problem import HardConstraints, LeastSquaresLevel, QpProblem
from wmm_qp.errors import SolverError


class QpBackend(abc.ABC):
    """A QP solver by name. ``solve`` raises SolverError, never returns NaN."""

    name: str = ""
    #: the least damping a level's Hessian gets on this backend (a solver that factors
    #: the Hessian needs it strictly convex where a level leaves directions free)
    min_regularisation: float = 0.0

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
        feasible x with that A_j x). Below the second level the stacked A_j are written as
        the rows of an orthonormal basis of their row space (their SVD): independent
        equality rows however many levels there are (a full-rank level above makes the
        stack of rows dependent); under the second level, A_1 as it is."""
        n = levels[0].A.shape[1]
        eye = _eye(n)
        regularisation = max(regularisation, self.min_regularisation)
        solutions: list[np.ndarray] = []
        x_prev: np.ndarray | None = None
        for k, level in enumerate(levels):
            P = level.A.T @ level.A + regularisation * eye
            c = -(level.A.T @ level.b)
            A = b = None
            if x_prev is not None:
                A = levels[0].A if k == 1 else kept_rows(np.vstack([lv.A for lv in levels[:k]]))
                b = A @ x_prev
            problem = QpProblem(P, c, hard.G, hard.h, A, b, hard.lb, hard.ub)
            x_prev = self.solve(problem, slot=f"level{k + 1}")
            solutions.append(x_prev)
        return solutions

    def reset(self) -> None:  # noqa: B027 - most backends keep nothing
        """Forget what was kept between calls (warm starts); the next solve starts cold."""


def kept_rows(A: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """An orthonormal basis (r x n) of the row space of A: A x = A y iff B x = B y, for
    the singular values above rtol x the largest."""
    _, s, vt = np.linalg.svd(A, full_matrices=False)
    if s.size == 0 or s[0] == 0.0:
        return np.zeros((0, A.shape[1]))
    return vt[s > rtol * s[0]]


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
