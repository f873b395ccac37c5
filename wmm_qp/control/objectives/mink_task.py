r"""Any mink task as an objective of a level."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from wmm_qp.control.mink_configuration import MinkConfiguration
from wmm_qp.control.stack.objective import Objective


class MinkTask(Objective):
    r"""A mink task's objective as rows on our velocity dq.

    mink's task asks, over a step dq_step = v dt (v = dq: qvel of the robot's model is
    our dq, :mod:`wmm_qp.control.mink_configuration`), for

        min ||W (J dq_step + alpha e)||^2 + mu ||dq_step||^2,
        W = diag(cost),  mu = lm_damping ||W alpha e||^2

    (its ``compute_qp_residual``: W J, -W alpha e, mu). Divided by dt^2 that is our
    ||A dq - b||^2 with

        A = [W J; sqrt(mu) I],    b = [-W alpha e / dt; 0].

    A task with a dense objective 1/2 dq_step^T H dq_step + c^T dq_step instead (mink's
    kinetic-energy regularisation) gives A = S^(1/2) U^T and b = -S^(-1/2) U^T c / dt
    (H = U S U^T; the directions H does not weigh left out). So a level of mink tasks
    (weights 1) is ``mink.solve_ik``'s problem; its ``damping`` d is one more task,
    ``mink.DampingTask(model, cost=sqrt(d))``.

    ``task``: the mink task object (its target may be changed between ticks); ``dt_s``:
    the control period (s), mink's step (``solve_ik``'s ``dt``); ``model``: the MuJoCo
    model its configuration is of (default: the task's own ``model`` if it has one, else
    :func:`~wmm_qp.control.mink_configuration.mink_model`); ``name``: its name in the
    stack (default: the mink class's, e.g. ``FrameTask``).
    """

    #: the mink class of a task-file element type (``type = "mink.FrameTask"``)
    mink_class: ClassVar[type | None] = None

    def __init__(
        self,
        robot,
        task: Any,
        *,
        dt_s: float,
        weight: float | None = None,
        model=None,
        name: str | None = None,
    ) -> None:
        super().__init__(weight)
        from mink.tasks import BaseTask

        if not isinstance(task, BaseTask):
            raise TypeError(f"{task!r} is not a mink task (mink.tasks.BaseTask)")
        if not (isinstance(dt_s, (int, float)) and 0.0 < dt_s < float("inf")):
            raise ValueError(f"dt_s must be a positive period in seconds, got {dt_s!r}")
        self.dt_s = float(dt_s)
        self.configuration = MinkConfiguration.of(task, robot, model)
        self.task = task
        self.name = name or type(task).__name__
        self._eye = np.eye(robot.nq)

    def rows(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        at = self.configuration.at(configuration.q)
        residual = self.task.compute_qp_residual(at)
        if residual is None:
            H, c = self.task.compute_qp_objective(at)
            return _square_root_rows(H, c, self.dt_s)
        WJ, We, mu = residual
        if mu <= 0.0:
            return WJ, We / self.dt_s
        A = np.vstack([WJ, np.sqrt(mu) * self._eye])
        return A, np.concatenate([We / self.dt_s, np.zeros(len(self._eye))])

    def __repr__(self) -> str:
        task = type(self.task).__name__
        return f"MinkTask(name={self.name!r}, task={task}, weight={self.weight:g})"


def _square_root_rows(H: np.ndarray, c: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, b) with A^T A = H and A^T b = -c / dt, on the directions H weighs."""
    s, U = np.linalg.eigh(0.5 * (H + H.T))
    keep = s > 1e-12 * max(s.max(initial=0.0), 1.0)
    root = np.sqrt(s[keep])
    A = root[:, None] * U[:, keep].T
    return A, -(U[:, keep].T @ c) / (root * dt_s)
