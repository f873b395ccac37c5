"""Faults injected from a task file's ``[faults]`` table, on purpose.

    injector = FaultInjector(task.faults)
    plant = FaultyPlant(plant, injector)              # stale / NaN / spiking sensors
    backend = FaultyBackend(backend, injector)        # raises / infeasible

The run's parts (:mod:`wmm_qp.runtime.build`) are wrapped only when a fault is
configured; what the tick does about a fault, injected or not, is the pipeline's
(:mod:`wmm_qp.runtime.pipeline`, with the reading guard of :mod:`wmm_qp.runtime.guard`).

The names are imported on first use: reading a task's ``[faults]``
(:mod:`wmm_qp.faults.config`) loads no solver wrapper.
"""

from wmm_qp.lazy import lazy

__getattr__, __all__ = lazy(
    __name__,
    {
        "FaultyBackend": "wmm_qp.faults.backend",
        "InjectedSolverError": "wmm_qp.faults.backend",
        "SOLVER_EXCEPTIONS": "wmm_qp.faults.config",
        "FaultConfig": "wmm_qp.faults.config",
        "FAULT_BITS": "wmm_qp.faults.injector",
        "FaultInjector": "wmm_qp.faults.injector",
        "FaultyPlant": "wmm_qp.faults.plant",
    },
)
