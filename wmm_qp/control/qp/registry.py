"""QP backends by name.

- direct: ``daqp-hier`` (the default: the whole hierarchy in one daqp call with break
  points, the sequential levels where it fails), ``daqp-direct`` (daqp's dense solver on
  each level of the sequential formulation) and ``proxsuite-warm`` (dense QP
  objects kept and warm-started per level);
- through qpsolvers: proxsuite, osqp, daqp, quadprog, clarabel, piqp.
"""

from __future__ import annotations

import importlib.util

import qpsolvers

from wmm_qp.control.qp.backend import QpBackend
from wmm_qp.control.qp.daqp_direct import DaqpDirectBackend
from wmm_qp.control.qp.daqp_hierarchical import DaqpHierarchicalBackend
from wmm_qp.control.qp.proxsuite_dense import ProxsuiteDenseBackend
from wmm_qp.control.qp.qpsolvers_backend import QPSOLVERS_BACKENDS, QpsolversBackend
from wmm_qp.errors import UnknownChoiceError

DEFAULT_SOLVER = "daqp-hier"
DIRECT_BACKENDS = {
    "daqp-direct": ("daqp", DaqpDirectBackend),
    "proxsuite-warm": ("proxsuite", ProxsuiteDenseBackend),
    "daqp-hier": ("daqp", DaqpHierarchicalBackend),
}


def available_solvers() -> list[str]:
    """Names of the installed backends: qpsolvers ones first, then the direct paths."""
    installed = set(qpsolvers.available_solvers)
    names = [name for name, (qs, _) in QPSOLVERS_BACKENDS.items() if qs in installed]
    names += [name for name, (mod, _) in DIRECT_BACKENDS.items() if importlib.util.find_spec(mod)]
    return names


def make_backend(name: str) -> QpBackend:
    """The backend called ``name``; UnknownChoiceError listing the installed ones."""
    choices = available_solvers()
    if name not in choices:
        raise UnknownChoiceError("QP solver", name, choices)
    if name in DIRECT_BACKENDS:
        return DIRECT_BACKENDS[name][1]()
    return QpsolversBackend(name)
