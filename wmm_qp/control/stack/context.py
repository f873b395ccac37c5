"""What a stack element is built with."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class BuildContext:
    """What an element is built with: the controller's robot model, the control period,
    the task's [controller] options (for controller-wide settings: the joint-velocity
    weights), the task's [feae] options (``feae``, a FeaeConfig: what FEAE's objectives
    measure; None: the paper's Table 1), and the obstacles around the robot (the
    task's ``[[obstacles]]``)."""

    robot: Any
    dt_s: float
    controller: Any
    feae: Any = None
    obstacles: tuple = ()
    _shared: dict = field(default_factory=dict, compare=False, repr=False)

    def feae_schedule(self):
        """The FEAE schedule of the [feae] options (a
        :class:`~wmm_qp.control.feae.FeaeSchedule`), one for every element of the stack
        built with this context: ``feae`` and ``feae_climb`` in one stack evaluate H once
        a tick and idle together."""
        if "feae" not in self._shared:
            from wmm_qp.control.feae import Feae, FeaeConfig, FeaeSchedule

            feae = self.feae if self.feae is not None else FeaeConfig()
            self._shared["feae"] = FeaeSchedule(Feae(self.robot, feae))
        return self._shared["feae"]
