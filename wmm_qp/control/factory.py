"""Controllers by name: ``pinv`` (eq. 2), ``hqp`` (strict stack), ``wqp`` (one level)."""

from __future__ import annotations

from wmm_qp.control.config import CONTROLLERS, ControllerConfig
from wmm_qp.control.controller import Controller
from wmm_qp.control.hqp import StackController
from wmm_qp.control.pinv import PinvController
from wmm_qp.errors import UnknownChoiceError

_KINDS = {"pinv": PinvController, "hqp": StackController, "wqp": StackController}


def make_controller(
    cfg: ControllerConfig, feae, robot, dt_s: float, *, stack=None, backend=None, obstacles=()
) -> Controller:
    """The controller named by ``cfg.kind`` on ``robot``; ``stack``: a StackSpec (default:
    the one [controller] describes); ``backend``: a QpBackend (default: [controller]
    ``solver``; pinv solves no QP); ``obstacles``: the surroundings."""
    if cfg.kind not in _KINDS:
        raise UnknownChoiceError("controller", cfg.kind, CONTROLLERS)
    kind = _KINDS[cfg.kind]
    return kind(cfg, feae, robot, dt_s, stack=stack, backend=backend, obstacles=obstacles)
