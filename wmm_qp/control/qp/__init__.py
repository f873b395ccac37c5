"""QP backends chosen by name (see registry.py) behind one small interface.

Imported on first use: ``wmm_qp.control.qp.problem`` alone loads no solver."""

from wmm_qp.lazy import lazy

__getattr__, __all__ = lazy(
    __name__,
    {
        "QpBackend": "wmm_qp.control.qp.backend",
        "HardConstraints": "wmm_qp.control.qp.problem",
        "LeastSquaresLevel": "wmm_qp.control.qp.problem",
        "QpProblem": "wmm_qp.control.qp.problem",
        "DEFAULT_SOLVER": "wmm_qp.control.qp.registry",
        "available_solvers": "wmm_qp.control.qp.registry",
        "make_backend": "wmm_qp.control.qp.registry",
    },
)
