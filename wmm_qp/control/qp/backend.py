"""The backend interface: solve one QP, or a lexicographic hierarchy of least squares."""

from __future__ import annotations

import abc

import numpy as np

from wmm_qp.control.qp.levels import solve_sequential
from wmm_qp.control.qp.problem import HardConstraints, LeastSquaresLevel, QpProblem
from wmm_qp.errors import SolverError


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
        """Lexicographic least squares: level k minimises ||A_k x - b_k||^2 subject to the
        hard constraints and to keeping every level above at its optimum. Returns the
        solution after each level.

        Default: the sequential formulation of :mod:`wmm_qp.control.qp.levels` (one
        well-conditioned QP per level through ``solve``, the levels below the first in
        the free directions of those above; ``regularisation``: the Hessians' floor)."""
        return solve_sequential(self, levels, hard, regularisation)

    def reset(self) -> None:  # noqa: B027 - most backends keep nothing
        """Forget what was kept between calls (warm starts); the next solve starts cold."""


def checked(x: np.ndarray | None, name: str) -> np.ndarray:
    """x as a finite float array, else SolverError."""
    if x is None:
        raise SolverError(f"{name}: no solution")
    x = np.asarray(x, dtype=float)
    if not np.isfinite(x).all():
        raise SolverError(f"{name}: non-finite solution")
    return x
