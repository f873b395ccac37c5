"""QP backends chosen by name (see registry.py) behind one small interface."""

from wmm_qp.control.qp.backend import QpBackend
from wmm_qp.control.qp.problem import HardConstraints, LeastSquaresLevel, QpProblem
from wmm_qp.control.qp.registry import (
    DEFAULT_SOLVER,
    available_solvers,
    describe_solvers,
    make_backend,
)

__all__ = [
    "DEFAULT_SOLVER",
    "HardConstraints",
    "LeastSquaresLevel",
    "QpBackend",
    "QpProblem",
    "available_solvers",
    "describe_solvers",
    "make_backend",
]
