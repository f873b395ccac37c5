"""Faults injected from a task file's ``[faults]`` table, and the loop's reading guard.

    injector = FaultInjector(task.faults)
    plant = FaultyPlant(plant, injector)                  # stale / NaN / spiking sensors
    controller.backend = FaultyBackend(controller.backend, injector)   # raises / infeasible

The loop (:mod:`wmm_qp.runtime.run`) installs the wrappers only when a fault is configured, and
always checks readings with :class:`SensorGuard`.
"""

from __future__ import annotations

from wmm_qp.faults.backend import FaultyBackend, InjectedSolverError
from wmm_qp.faults.config import SOLVER_EXCEPTIONS, FaultConfig
from wmm_qp.faults.injector import FAULT_BITS, FaultInjector
from wmm_qp.faults.plant import FaultyPlant
from wmm_qp.runtime.guard import CONTROLLER_RAISED, IMPLAUSIBLE, NONFINITE, STALE, SensorGuard

__all__ = [
    "CONTROLLER_RAISED",
    "FAULT_BITS",
    "IMPLAUSIBLE",
    "NONFINITE",
    "SOLVER_EXCEPTIONS",
    "STALE",
    "FaultConfig",
    "FaultInjector",
    "FaultyBackend",
    "FaultyPlant",
    "InjectedSolverError",
    "SensorGuard",
]
