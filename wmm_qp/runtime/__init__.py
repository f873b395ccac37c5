"""Running a task: the control tick in steps (:mod:`~wmm_qp.runtime.pipeline`), the loop
with its recording and signals (:func:`run_task`), the sensor guard."""

from wmm_qp.lazy import lazy

__getattr__, __all__ = lazy(
    __name__,
    {
        "RunResult": "wmm_qp.runtime.run",
        "run_meta": "wmm_qp.runtime.run",
        "run_task": "wmm_qp.runtime.run",
        "Pipeline": "wmm_qp.runtime.pipeline",
    },
)
