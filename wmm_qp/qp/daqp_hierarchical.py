"""Direct path: daqp's prioritised solve, the whole hierarchy in one call.

``daqp.solve`` with ``break_points`` treats its constraint list as priority groups:
the first group (simple bounds, then G x <= h) is kept, each following group (a
level's A_k x = b_k) is met as well as the groups above allow, in the least-squares
sense; the Hessian term (here regularisation * I) is the lowest priority. A single
QP goes to plain ``daqp.solve``.
"""

from __future__ import annotations

import daqp
import numpy as np

from wmm_qp.errors import SolverError
from wmm_qp.qp.backend import QpBackend, checked
from wmm_qp.qp.problem import HardConstraints, LeastSquaresLevel, QpProblem

_BIG = 1e30
_OK = (1, 2)  # optimal; optimal with soft constraints relaxed


class DaqpHierarchicalBackend(QpBackend):
    """daqp called directly: single QPs and the hierarchical solve with break points."""

    name = "daqp-hier"

    def __init__(self, rho_soft: float = 1e-9) -> None:
        self.rho_soft = rho_soft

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
            sense.append(np.full(problem.A.shape[0], 5, dtype=np.int32))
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
        lb = np.full(n, -_BIG) if hard.lb is None else np.maximum(hard.lb, -_BIG)
        ub = np.full(n, _BIG) if hard.ub is None else np.minimum(hard.ub, _BIG)
        rows, upper, lower = [], [ub], [lb]
        breaks = [n]
        if hard.G is not None and hard.G.shape[0]:
            rows.append(hard.G)
            upper.append(np.minimum(hard.h, _BIG))
            lower.append(np.full(hard.G.shape[0], -_BIG))
            breaks[0] += hard.G.shape[0]
        for level in levels:
            rows.append(level.A)
            upper.append(level.b)
            lower.append(level.b)
            breaks.append(breaks[-1] + level.A.shape[0])
        A = np.vstack(rows)
        bu, bl = np.concatenate(upper), np.concatenate(lower)
        sense = np.zeros(bu.shape[0], dtype=np.int32)
        x = self._call(
            regularisation * np.eye(n), np.zeros(n), A, bu, bl, sense,
            np.asarray(breaks, dtype=np.int32),
        )  # fmt: skip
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
