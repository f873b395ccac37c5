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
