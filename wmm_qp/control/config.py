"""The ``[controller]`` table of a task file.

Besides the controller-wide settings (kind, solver, gains of eq. 3, regularisation,
recovery, stuck tolerance, the joint-velocity weights), several options configure the
elements of the default stack (:func:`wmm_qp.control.stack.default_stack`; listed in
``STACK_SHORTHANDS`` there). A task file that declares its own ``[stack]`` sets those in
the stack's blocks instead, and [controller] refuses them.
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
    K_x: float = option(10.0, "closed-loop gain of eq. 3, position", unit="1/s", positive=True)
    K_rot: float = option(10.0, "orientation hold gain", unit="1/s", positive=True)
    joint_limit_margin_rad: float = option(
        0.08, "joints stay this far inside their position limits (QP controllers)",
        unit="rad", nonnegative=True,
    )  # fmt: skip
    joint_limit_gain: float = option(
        0.5, "fraction of the distance to a position bound one tick may use", lo=1e-6, hi=1.0
    )
    torque_margin: float = option(0.95, "torque bound as a fraction of tau_lim", lo=1e-6, hi=1.0)
    torque_bound: bool = option(True, "bound the linearised static joint torque")
    torque_horizon_s: float = option(
        0.0, "look-ahead T of the torque bound, tau_s(q + dq T, f + df T) (constraints/torque.py);"
        " below one control tick it is one tick",
        unit="s", nonnegative=True,
    )  # fmt: skip
    rated_load_n: float = option(
        0.0, "hqp/wqp: the headroom task also keeps the arm able to carry this vertical load"
        " (N, downward) at the end effector, whatever the estimate says (the cane gets ready"
        " for its rated load before it arrives; objectives/torque_headroom.py); 0 = the estimate"
        " only (the paper)", unit="N", nonnegative=True,
    )  # fmt: skip
    torque_load_rate: bool = option(
        False, "the hard torque bound also extrapolates the load at its estimated rate"
    )
    headroom_task: bool = option(
        True,
        "hqp/wqp: the torque-headroom task between the end-effector task and FEAE"
        " (objectives/torque_headroom.py)",
    )
    headroom_margin: float = option(
        0.85, "headroom task: predicted torque kept below this fraction of tau_lim", lo=1e-6, hi=1.0
    )
    headroom_horizon_s: float = option(
        0.5, "headroom task: prediction horizon T (load extrapolated at its rate)",
        unit="s", positive=True,
    )  # fmt: skip
    headroom_damping: float = option(
        3.0, "hqp: damping mu of the headroom level, min ||A dq - b||^2 + mu (dq - dq_N)^T W"
        " (dq - dq_N) (objectives/torque_headroom.py); 0 = an undamped level of its own",
        unit="Nm^2 s^2/rad^2", nonnegative=True,
    )  # fmt: skip
    wqp_headroom_weight: float = option(
        1e2, "wqp: weight of the headroom task (Nm^-2 s^2 against FEAE's 1)", positive=True
    )
    torque_load_rate_filter_s: float = option(
        0.3, "time constant of the filtered derivative that estimates df_ext/dt",
        unit="s", positive=True,
    )  # fmt: skip
    accel_torque_time_s: float = option(
        0.011, "velocity time constant T_a of the arm's low-level loop: a command change costs"
        " M_a (dq - dq_prev) / T_a of torque (constraints/acceleration_torque.py); 0 = no"
        " such bound",
        unit="s", nonnegative=True,
    )  # fmt: skip
    accel_torque_margin: float = option(
        1.0, "acceleration-torque bound as a fraction of tau_lim", lo=1e-6, hi=1.0
    )
    load_envelope: bool = option(
        True, "keep the arm where it could carry the robot file's rated_support_load_n at"
        " the handle within its torque limits (constraints/load_envelope.py; QP controllers)",
    )  # fmt: skip
    joint_accel_bound: bool = option(
        True, "bound the change of each arm joint's command per tick by the robot file's"
        " [arm] ddq_max_rad_s2 (constraints/joint_acceleration.py; QP controllers)",
    )  # fmt: skip
    wheel_accel_bound: bool = option(
        True, "bound the change of the commanded wheel speeds per tick by the robot file's"
        " [base] wheel_accel_max_rad_s2 (constraints/wheel_acceleration.py; QP controllers)",
    )  # fmt: skip
    collision: bool = option(
        True, "keep the robot clear of the task's [[obstacles]] and of itself (the robot"
        " file's [collision] pairs; constraints/collision.py, at its defaults)",
    )  # fmt: skip
    torque_recovery_gain: float = option(
        1.0, "fraction of a torque bound's violation the recovery level removes per tick",
        lo=1e-6, hi=1.0,
    )  # fmt: skip
    speed_scale: float = option(
        1.0, "joint and wheel speed bounds as a fraction of the robot's", lo=1e-6, hi=1.0
    )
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
    wqp_task_weight: float = option(
        EE_SHARED_LEVEL_WEIGHT, "wqp: weight of the end-effector task against the FEAE level's 1",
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
