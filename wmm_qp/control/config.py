"""The ``[controller]`` table of a task file: the controller-wide settings (kind, solver,
regularisation, recovery, stuck tolerance, the load-rate filter, the
joint-velocity weights). The stack's elements keep their own options (``[stack.<name>]``,
:mod:`wmm_qp.control.stack_spec`); the names that once configured them here are refused
with the new one (``MOVED`` there).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.options import option

CONTROLLERS = ("pinv", "hqp", "wqp")
# the end effector's weight where it shares a level (wqp's, and a declared stack's default)
EE_SHARED_LEVEL_WEIGHT = 1e4


@dataclass(frozen=True)
class ControllerConfig:
    kind: str = option("hqp", "redundancy resolution", choices=CONTROLLERS)
    solver: str = option("daqp-hier", "QP backend (see `wmm-qp solvers`)")
    torque_load_rate_filter_s: float = option(
        0.3, "time constant of the filtered derivative that estimates df_ext/dt",
        unit="s", positive=True,
    )  # fmt: skip
    torque_recovery_gain: float = option(
        1.0, "fraction of a torque bound's violation the recovery level removes per tick",
        lo=1e-6, hi=1.0,
    )  # fmt: skip
    arm_velocity_weight: float = option(
        1.0,
        "weight of the arm joints' velocities against the base's in the secondary level"
        " (and in eq. 2 as a weighted pseudoinverse): > 1 puts the end effector's motion on"
        " the base, so the arm does not creep while the user leads; 1 is the paper's eq. 2",
        positive=True,
    )
    base_yaw_weight: float = option(
        1.0,
        "weight of the base's yaw rate in the same places: >> arm_velocity_weight keeps the"
        " heading, so that the base gets round an obstacle by moving sideways rather than"
        " by pivoting about the handle; 1 is the paper's eq. 2",
        positive=True,
    )
    regularisation: float = option(
        1e-10, "damping added to every QP level's Hessian (keeps it positive definite)",
        positive=True,
    )  # fmt: skip
    stuck_tol: float = option(
        1e-4, "primary-task residual ||J dq - dx_r|| above which a tick is 'primary_stuck'",
        positive=True,
    )  # fmt: skip


def velocity_weights(cfg: ControllerConfig, robot) -> np.ndarray:
    """W = diag(1, 1, w_yaw, w_arm, ..., w_arm) (10): the joint-velocity weights of the
    secondary level and of eq. 2's weighted pseudoinverse (``base_yaw_weight``,
    ``arm_velocity_weight``; all 1 is the paper's)."""
    w = np.ones(robot.nq)
    w[robot.n_base - 1] = cfg.base_yaw_weight
    w[robot.n_base :] = cfg.arm_velocity_weight
    return w
