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

from dataclasses import dataclass

import numpy as np

from wmm_qp.control.stack.objective import Objective
from wmm_qp.options import CheckedOptions, option


def feae_at(configuration, schedule) -> tuple[object, np.ndarray]:
    """(FEAE's value at the configuration (a :class:`~wmm_qp.control.feae.FeaeValue`, None
    without a schedule), dq_N (10, rad/s; eq. 30, zero where FEAE does not climb)) from a
    FEAE schedule, evaluated once per configuration whoever asks first."""
    if schedule is None:
        return None, np.zeros(configuration.robot.nq)
    return configuration.cached(
        schedule, lambda: schedule.evaluate(configuration.q, configuration.J)
    )


class FeaeObjective(Objective):
    """What FEAE's objectives share: the measure H of eq. 29 (``feae``, a
    :class:`~wmm_qp.control.feae.Feae`: the force ellipsoid of the arm's torque limits) and
    its schedule (``schedule``: when the gradient is computed, when FEAE idles), which
    they own and keep between ticks (``observe``, ``reset``).

    Made with the [feae] options ``feae`` (a :class:`~wmm_qp.control.feae_config.
    FeaeConfig`; None: the paper's Table 1), or with another FEAE objective's
    ``schedule``, shared (one evaluation per tick for both)."""

    def __init__(self, robot, weight: float | None = None, feae=None, schedule=None) -> None:
        super().__init__(weight)
        if schedule is None:
            from wmm_qp.control.feae import Feae, FeaeConfig, FeaeSchedule

            schedule = FeaeSchedule(Feae(robot, feae if feae is not None else FeaeConfig()))
        #: when grad H is computed and when FEAE idles; ``schedule.feae``: H itself
        self.schedule = schedule
        self.feae = schedule.feae

    def dq_n(self, configuration) -> np.ndarray:
        """eq. 30's dq_N (10, rad/s) at the configuration (zero where FEAE does not climb)."""
        return feae_at(configuration, self.schedule)[1]

    def observe(self, configuration, dq: np.ndarray, dt: float) -> None:
        self.schedule.observe(dq, dt)

    def reset(self) -> None:
        self.schedule.reset()


class FeaeVelocity(FeaeObjective):
    """sqrt(W) dq = sqrt(W) dq_N (10 rows). W = diag(1, 1, w_yaw, w_arm, ..., w_arm)
    weighs the arm's joint velocities and the base's yaw rate against the base's
    translation (``joint_weights``, from its options; all 1 is eq. 2; pinv's weighted
    pseudoinverse reads the same); dq_N is eq. 30's velocity (:meth:`dq_n`)."""

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        arm_velocity_weight: float = option(
            1.0,
            "weight of the arm joints' velocities against the base's (and in eq. 2 as a"
            " weighted pseudoinverse): > 1 puts the end effector's motion on the base, so"
            " the arm does not creep while the user leads; 1 is the paper's eq. 2",
            positive=True,
        )
        base_yaw_weight: float = option(
            1.0,
            "weight of the base's yaw rate in the same places: >> arm_velocity_weight keeps"
            " the heading, so that the base gets round an obstacle by moving sideways rather"
            " than by pivoting about the handle; 1 is the paper's eq. 2",
            positive=True,
        )

    def __init__(
        self, robot, options: Options | None = None, weight: float | None = None,
        feae=None, schedule=None,
    ) -> None:  # fmt: skip
        super().__init__(robot, weight, feae, schedule)
        self.options = options or self.Options()
        w = np.ones(robot.nq)
        w[robot.n_base - 1] = self.options.base_yaw_weight
        w[robot.n_base :] = self.options.arm_velocity_weight
        #: W's diagonal (10): diag(1, 1, w_yaw, w_arm, ..., w_arm)
        self.joint_weights = w
        self._sqrt_w = np.sqrt(w)
        self._A = np.diag(self._sqrt_w)

    @classmethod
    def from_params(cls, ctx, weight: float | None = None, **params) -> FeaeVelocity:
        options = cls.Options(**params)
        return cls(ctx.robot, options, weight=weight, schedule=ctx.feae_schedule())

    def rows(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        return self._A, self._sqrt_w * self.dq_n(configuration)


class FeaeClimb(FeaeObjective):
    """dq_N^T dq = ||dq_N||^2 (one row, (rad/s)^2); no rows while dq_N = 0 (FEAE off, idle
    at its optimum, or at a singularity)."""

    @classmethod
    def from_params(cls, ctx, weight: float | None = None, **params) -> FeaeClimb:
        return cls(ctx.robot, weight=weight, schedule=ctx.feae_schedule())

    def rows(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        dq_n = self.dq_n(configuration)
        s = float(dq_n @ dq_n)
        if s == 0.0:
            return np.zeros((0, dq_n.size)), np.zeros(0)
        return dq_n[None, :], np.array([s])
