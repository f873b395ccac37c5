"""QP backends chosen by name (see registry.py) behind one small interface.

Imported on first use: ``wmm_qp.control.qp.problem`` alone loads no solver."""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "QpBackend": "wmm_qp.control.qp.backend",
    "HardConstraints": "wmm_qp.control.qp.problem",
    "LeastSquaresLevel": "wmm_qp.control.qp.problem",
    "QpProblem": "wmm_qp.control.qp.problem",
    "DEFAULT_SOLVER": "wmm_qp.control.qp.registry",
    "available_solvers": "wmm_qp.control.qp.registry",
    "describe_solvers": "wmm_qp.control.qp.registry",
    "make_backend": "wmm_qp.control.qp.registry",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'wmm_qp.control.qp' has no attribute {name!r}")
