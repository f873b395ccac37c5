"""FEAE's objectives: eq. 2's null-space motion ``feae``, or the climb alone ``feae_climb``.

``feae``, gradient ascent plus regularisation, ||dq - dq_N||^2_W. Expanded,
(dq - dq_N)^T W (dq - dq_N) = dq^T W dq - 2 dq_N^T W dq + const: the linear term climbs H
(dq_N = k_N [0; grad H], eq. 30) and the quadratic term is the least-norm regularisation.
Below the end-effector objective in a strict stack, with W = I, the minimiser is eq. 2:
dq = J+ dx_r + (I - J+ J) dq_N. With FEAE off (dq_N = 0) it is the plain least-norm
level. It has full rank: a level below it has no freedom left.

``feae_climb``, one row: dq_N^T dq = dq_N^T dq_N, H rising along its gradient at the rate
eq. 30 asks (dH/dt = grad H . dq_N), and nothing else: what eq. 2's null-space term does
to H, leaving the rest of the end effector's null space to the levels below it.
"""

from __future__ import annotations

import numpy as np

from wmm_qp.control.config import velocity_weights
from wmm_qp.control.stack.objective import Objective


def feae_at(configuration, schedule) -> tuple[object, np.ndarray]:
    """(FEAE's value at the configuration (a :class:`~wmm_qp.control.feae.FeaeValue`, None
    while off), dq_N (10, rad/s; eq. 30, zero where FEAE does not climb)) from the
    controller's FEAE schedule, evaluated once per configuration whoever asks first."""
    if schedule is None:
        return None, np.zeros(configuration.robot.nq)
    return configuration.cached(
        schedule, lambda: schedule.evaluate(configuration.q, configuration.J)
    )


class FeaeVelocity(Objective):
    """sqrt(W) dq = sqrt(W) dq_N (10 rows). W = diag(1, 1, w_yaw, w, ..., w) weighs the
    arm's joint velocities and the base's yaw rate against the base's translation
    (:func:`wmm_qp.control.config.velocity_weights`; all 1 is eq. 2); dq_N is eq. 30's
    velocity from the FEAE schedule it is given (:func:`feae_at`; none: zero)."""

    def __init__(
        self, robot, joint_weights: np.ndarray | None = None, weight: float | None = None,
        schedule=None,
    ) -> None:  # fmt: skip
        super().__init__(weight)
        w = np.ones(robot.nq) if joint_weights is None else np.asarray(joint_weights, float)
        if w.shape != (robot.nq,) or not (np.isfinite(w).all() and (w > 0).all()):
            raise ValueError(f"joint_weights must be {robot.nq} positive numbers")
        self.schedule = schedule
        self._sqrt_w = np.sqrt(w)
        self._A = np.diag(self._sqrt_w)

    @classmethod
    def from_params(cls, ctx, weight: float | None = None, **params) -> FeaeVelocity:
        weights = velocity_weights(ctx.controller, ctx.robot)
        return cls(ctx.robot, weights, weight=weight, schedule=ctx.feae_schedule)

    def rows(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        return self._A, self._sqrt_w * feae_at(configuration, self.schedule)[1]


class FeaeClimb(Objective):
    """dq_N^T dq = ||dq_N||^2 (one row, (rad/s)^2); no rows while dq_N = 0 (FEAE off, idle
    at its optimum, or at a singularity)."""

    def __init__(self, robot=None, weight: float | None = None, schedule=None) -> None:
        super().__init__(weight)
        self.schedule = schedule

    @classmethod
    def from_params(cls, ctx, weight: float | None = None, **params) -> FeaeClimb:
        return cls(ctx.robot, weight=weight, schedule=ctx.feae_schedule)

    def rows(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        dq_n = feae_at(configuration, self.schedule)[1]
        s = float(dq_n @ dq_n)
        if s == 0.0:
            return np.zeros((0, dq_n.size)), np.zeros(0)
        return dq_n[None, :], np.array([s])
