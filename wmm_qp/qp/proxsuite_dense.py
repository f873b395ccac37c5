"""Direct path: proxsuite's dense QP objects, kept per problem slot and warm-started.

qpsolvers' proxqp path builds a new solver every call; here each slot ("level1",
"level2", ...) keeps its ``proxsuite.proxqp.dense.QP`` and calls ``update`` with the
new matrices, starting from the previous tick's primal and dual solution.
"""

from __future__ import annotations

import numpy as np
import proxsuite

from wmm_qp.errors import SolverError
from wmm_qp.qp.backend import QpBackend, checked
from wmm_qp.qp.problem import QpProblem

_BIG = 1e20  # proxsuite's stand-in for an infinite bound


class ProxsuiteDenseBackend(QpBackend):
    """Warm-started proxsuite dense QP with native box constraints."""

    name = "proxsuite-warm"

    def __init__(self, eps_abs: float = 1e-9) -> None:
        self.eps_abs = eps_abs
        self._slots: dict[tuple, proxsuite.proxqp.dense.QP] = {}

    def solve(self, problem: QpProblem, slot: str = "") -> np.ndarray:
        n = problem.n
        n_eq = 0 if problem.A is None else problem.A.shape[0]
        n_in = 0 if problem.G is None else problem.G.shape[0]
        box = problem.lb is not None or problem.ub is not None
        key = (slot, n, n_eq, n_in, box)
        lb = ub = None
        if box:
            lb = np.full(n, -_BIG) if problem.lb is None else np.maximum(problem.lb, -_BIG)
            ub = np.full(n, _BIG) if problem.ub is None else np.minimum(problem.ub, _BIG)
        lo = None if n_in == 0 else np.full(n_in, -_BIG)
        h = None if n_in == 0 else np.minimum(problem.h, _BIG)
        try:
            qp = self._slots.get(key)
            if qp is None:
                qp = proxsuite.proxqp.dense.QP(n, n_eq, n_in, box)
                qp.settings.eps_abs = self.eps_abs
                qp.settings.eps_rel = 0.0
                qp.settings.initial_guess = (
                    proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
                )
                args = (problem.P, problem.c, problem.A, problem.b, problem.G, lo, h)
                if box:
                    qp.init(*args, lb, ub)
                else:
                    qp.init(*args)
                self._slots[key] = qp
            else:
                args = (problem.P, problem.c, problem.A, problem.b, problem.G, lo, h)
                if box:
                    qp.update(*args, lb, ub, update_preconditioner=False)
                else:
                    qp.update(*args, update_preconditioner=False)
            qp.solve()
        except Exception as exc:
            self._slots.pop(key, None)
            raise SolverError(f"{self.name}: {exc}") from exc
        status = qp.results.info.status
        if status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
            self._slots.pop(key, None)  # start cold next time
            raise SolverError(f"{self.name}: {status}")
        return checked(qp.results.x.copy(), self.name)
