"""A dense QP and a least-squares level of a hierarchy, in one notation for every backend.

QP:  min_x 1/2 x^T P x + c^T x   s.t.  G x <= h,  A x = b,  lb <= x <= ub.

Any of (G, h), (A, b), (lb, ub) may be None. Entries of lb / ub may be +-inf.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.compiled import OM, OV, RV, kernel


@dataclass
class QpProblem:
    """A dense convex QP (P symmetric positive semidefinite)."""

    P: np.ndarray
    c: np.ndarray
    G: np.ndarray | None = None
    h: np.ndarray | None = None
    A: np.ndarray | None = None
    b: np.ndarray | None = None
    lb: np.ndarray | None = None
    ub: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.c.shape[0]

    def violation(self, x: np.ndarray) -> float:
        """The largest constraint violation of x (0 when x is feasible)."""
        worst = inequality_violation(self.G, self.h, self.lb, self.ub, x)
        if self.A is not None and self.A.shape[0]:
            worst = max(worst, float(np.max(np.abs(self.A @ x - self.b), initial=0.0)))
        return worst


@kernel((OM, OV, OV, OV, RV))
def inequality_violation(G, h, lb, ub, x):  # pragma: no cover - compiled
    """The largest violation of G x <= h and lb <= x <= ub (0 inside; None: absent).

    max(0, max_i (g_i x - h_i), max_j (lb_j - x_j), max_j (x_j - ub_j)), one compiled
    pass (a NaN term counts as no violation, as max(0.0, nan) did)."""
    worst = 0.0
    if G is not None:
        for i in range(G.shape[0]):
            v = -h[i]
            for j in range(x.shape[0]):
                v += G[i, j] * x[j]
            if v > worst:
                worst = v
    if lb is not None:
        for j in range(x.shape[0]):
            v = lb[j] - x[j]
            if v > worst:
                worst = v
    if ub is not None:
        for j in range(x.shape[0]):
            v = x[j] - ub[j]
            if v > worst:
                worst = v
    return worst


@dataclass
class LeastSquaresLevel:
    """One level of a lexicographic hierarchy: minimise ||A x - b||^2 (A: k x n).
    ``index``: its position among the stack's declared levels (0: the first)."""

    A: np.ndarray
    b: np.ndarray
    name: str = ""
    index: int = 0


@dataclass
class HardConstraints:
    """The bounds every level keeps: G x <= h and lb <= x <= ub (either may be None)."""

    G: np.ndarray | None = None
    h: np.ndarray | None = None
    lb: np.ndarray | None = None
    ub: np.ndarray | None = None

    def violation(self, x: np.ndarray) -> float:
        """How far x breaks these constraints (0 inside)."""
        return inequality_violation(self.G, self.h, self.lb, self.ub, x)
