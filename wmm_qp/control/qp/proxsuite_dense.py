"""Direct path: proxsuite's dense QP objects, kept per problem slot and warm-started.

qpsolvers' proxqp path builds a new solver every call; here each slot ("level1",
"level2", ...) keeps its ``proxsuite.proxqp.dense.QP`` and calls ``update`` with the
new matrices, starting from the previous tick's primal and dual solution.

A warm start from a far point (a jump in q, a bound that switched) can make proxsuite's
augmented-Lagrangian loop crawl: one benchmarked tick took 38.8 s under the defaults
(max_iter 10000 outer x max_iter_in 1500 inner iterations). proxsuite 0.8's dense
solver has no time limit, so the iteration counts are capped instead: ``max_iter`` =
1000 outer x ``max_iter_in`` = 50 inner (at most 5e4 Newton steps, ~9 us each on this
machine). On the bench's configurations (hqp and wqp, 20 rounds of 32) every solve
that solved under the defaults solves under the caps (the statuses are the same), in
at most 1728 inner iterations, and the slowest solve fell from 75 to 17 ms; caps of
500 x 20 cut a level-1 solve short. A solve that hits the cap is retried once cold
(``InitialGuess.NO_INITIAL_GUESS``) before SolverError; an infeasibility verdict is
not retried (a cold start does not change it, and proving it again cold can take
seconds).
"""

from __future__ import annotations

import numpy as np
import proxsuite

from wmm_qp.control.qp.backend import QpBackend, checked
from wmm_qp.control.qp.problem import QpProblem
from wmm_qp.errors import SolverError

_BIG = 1e20  # proxsuite's stand-in for an infinite bound
_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
_MAX_ITER = proxsuite.proxqp.QPSolverOutput.PROXQP_MAX_ITER_REACHED
_WARM = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
_COLD = proxsuite.proxqp.InitialGuess.NO_INITIAL_GUESS


class ProxsuiteDenseBackend(QpBackend):
    """Warm-started proxsuite dense QP with native box constraints."""

    name = "proxsuite-warm"

    def __init__(self, eps_abs: float = 1e-9, max_iter: int = 1000, max_iter_in: int = 50) -> None:
        if max_iter < 1 or max_iter_in < 1:
            raise ValueError("max_iter and max_iter_in must be >= 1")
        self.eps_abs = eps_abs
        self.max_iter, self.max_iter_in = int(max_iter), int(max_iter_in)
        self._slots: dict[tuple, proxsuite.proxqp.dense.QP] = {}
        self.cold_retries = 0  # solves that needed the cold retry (diagnostics)

    def reset(self) -> None:
        """Drop the kept QP objects: the next solve of every slot starts cold."""
        self._slots.clear()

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
                qp.settings.max_iter = self.max_iter
                qp.settings.max_iter_in = self.max_iter_in
                qp.settings.initial_guess = _WARM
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
            status = qp.results.info.status
            if status == _MAX_ITER and qp.settings.initial_guess == _WARM:
                # the warm start may be what made it crawl: once more from scratch (not
                # after an infeasibility verdict, which a cold start does not change)
                self.cold_retries += 1
                qp.settings.initial_guess = _COLD
                try:
                    qp.solve()
                finally:
                    qp.settings.initial_guess = _WARM
                status = qp.results.info.status
        except Exception as exc:
            self._slots.pop(key, None)
            raise SolverError(f"{self.name}: {exc}") from exc
        if status != _SOLVED:
            self._slots.pop(key, None)  # start cold next time
            raise SolverError(f"{self.name}: {status}")
        return checked(qp.results.x.copy(), self.name)
