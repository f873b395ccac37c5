"""Faults injected from a task file's ``[faults]`` table, on purpose.

    injector = FaultInjector(task.faults)
    plant = FaultyPlant(plant, injector)              # stale / NaN / spiking sensors
    backend = FaultyBackend(backend, injector)        # raises / infeasible

The run's parts (:mod:`wmm_qp.runtime.build`) are wrapped only when a fault is
configured; what the tick does about a fault, injected or not, is the pipeline's
(:mod:`wmm_qp.runtime.pipeline`, with the reading guard of :mod:`wmm_qp.runtime.guard`).
"""

from __future__ import annotations

from wmm_qp.faults.backend import FaultyBackend, InjectedSolverError
from wmm_qp.faults.config import SOLVER_EXCEPTIONS, FaultConfig
from wmm_qp.faults.injector import FAULT_BITS, FaultInjector
from wmm_qp.faults.plant import FaultyPlant

__all__ = [
    "FAULT_BITS",
    "SOLVER_EXCEPTIONS",
    "FaultConfig",
    "FaultInjector",
    "FaultyBackend",
    "FaultyPlant",
    "InjectedSolverError",
]
