"""Redundancy resolution: the pseudoinverse baseline (eq. 2) and the QP controllers.

ctrl = make_controller(cfg, feae, robot, dt_s)
out = ctrl.step(q, dx_r, f_ext_world_n)   # ControlOutput (status.py)
"""

from __future__ import annotations

from wmm_qp.control.controllers.base import Controller
from wmm_qp.control.controllers.config import CONTROLLERS, ControllerConfig
from wmm_qp.control.controllers.hqp import HqpController
from wmm_qp.control.controllers.pinv import PinvController
from wmm_qp.control.controllers.status import STATUSES, ControlOutput
from wmm_qp.control.controllers.wqp import WqpController
from wmm_qp.errors import UnknownChoiceError

_KINDS = {"pinv": PinvController, "hqp": HqpController, "wqp": WqpController}


def make_controller(cfg: ControllerConfig, feae, robot, dt_s: float) -> Controller:
    """The controller named by ``cfg.kind`` (pinv, hqp, wqp) on ``robot``."""
    if cfg.kind not in _KINDS:
        raise UnknownChoiceError("controller", cfg.kind, CONTROLLERS)
    return _KINDS[cfg.kind](cfg, feae, robot, dt_s)


__all__ = [
    "CONTROLLERS",
    "STATUSES",
    "ControlOutput",
    "Controller",
    "ControllerConfig",
    "HqpController",
    "PinvController",
    "WqpController",
    "make_controller",
]
