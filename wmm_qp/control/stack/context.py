"""What a stack element is built with."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class BuildContext:
    """What an element is built with: the controller's robot model, the control period,
    the task's [controller] options (for controller-wide settings: the joint-velocity
    weights), the controller's FEAE schedule (:class:`~wmm_qp.control.feae.FeaeSchedule`,
    which the FEAE objectives evaluate), and the obstacles around the robot (the task's
    ``[[obstacles]]``)."""

    robot: Any
    dt_s: float
    controller: Any
    feae_schedule: Any = None
    obstacles: tuple = ()
