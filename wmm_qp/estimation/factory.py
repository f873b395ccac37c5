"""Observers by name: ``ndob`` (the paper's, sec. 3.2) and ``momentum``."""

from __future__ import annotations

from wmm_qp.errors import UnknownChoiceError
from wmm_qp.estimation.base import ForceObserver
from wmm_qp.estimation.config import OBSERVERS, ObserverConfig
from wmm_qp.estimation.momentum import MomentumObserver
from wmm_qp.estimation.ndob import Ndob
from wmm_qp.robot import RobotModel
from wmm_qp.robot.friction import FrictionParams

_KINDS: dict[str, type[ForceObserver]] = {"ndob": Ndob, "momentum": MomentumObserver}
assert set(_KINDS) == set(OBSERVERS)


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
