"""The ``[controller]`` table of a task file: the controller-wide settings (kind, solver,
regularisation, recovery, stuck tolerance, the load-rate filter). The stack's elements
keep their own options (``[stack.<name>]``, :mod:`wmm_qp.control.stack_spec`); the
names that once configured them here are refused with the new one (``MOVED`` there).
"""

from __future__ import annotations

from dataclasses import dataclass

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
    regularisation: float = option(
        1e-10, "damping added to every QP level's Hessian (keeps it positive definite)",
        positive=True,
    )  # fmt: skip
    stuck_tol: float = option(
        1e-4, "primary-task residual ||J dq - dx_r|| above which a tick is 'primary_stuck'",
        positive=True,
    )  # fmt: skip
