"""Running a task: the control tick in steps (:mod:`~wmm_qp.runtime.pipeline`), the loop
with its recording and signals (:func:`run_task`), the sensor guard."""

from wmm_qp.runtime.run import RunResult, run_meta, run_task

__all__ = ["RunResult", "run_meta", "run_task"]
