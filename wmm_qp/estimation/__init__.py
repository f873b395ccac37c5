"""External-force estimation from joint torques: NDOB (paper sec. 3.2), momentum observer.

obs = make_observer(cfg, robot_est, dt_s, friction_est)
est = obs.update(reading)        # ForceEstimate: f_world_n, f_deadbanded_n, tau_d_nm
"""

from __future__ import annotations

from wmm_qp.errors import UnknownChoiceError
from wmm_qp.estimation.base import ForceEstimate, ForceObserver, deadband
from wmm_qp.estimation.config import OBSERVERS, ObserverConfig
from wmm_qp.estimation.momentum import MomentumObserver
from wmm_qp.estimation.ndob import Ndob, ndob_poles
from wmm_qp.robot import RobotModel
from wmm_qp.robot.friction import FrictionParams

_KINDS: dict[str, type[ForceObserver]] = {"ndob": Ndob, "momentum": MomentumObserver}
assert set(_KINDS) == set(OBSERVERS)

__all__ = [
    "ForceEstimate",
    "ForceObserver",
    "MomentumObserver",
    "Ndob",
    "ObserverConfig",
    "deadband",
    "make_observer",
    "ndob_poles",
]


def make_observer(
    cfg: ObserverConfig,
    robot_est: RobotModel,
    dt_s: float,
    friction_params_est: FrictionParams | None = None,
) -> ForceObserver:
    """The observer named by ``cfg.kind``, on the observer's own model and friction."""
    if cfg.kind not in _KINDS:
        raise UnknownChoiceError("observer", cfg.kind, list(_KINDS))
    return _KINDS[cfg.kind](cfg, robot_est, dt_s, friction_params_est)
