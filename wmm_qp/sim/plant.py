"""A simulated robot: a :class:`~wmm_qp.robot.interface.RobotDriver` that the simulation
runner steps, and that knows its ground truth."""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass

import numpy as np

from wmm_qp.robot.interface import RobotDriver


@dataclass(frozen=True)
class PlantTruth:
    """Ground truth, for metrics only (the F/T sensor of the paper, the exact state).

    f_ext_world_n: the force ON the robot at the handle point, world frame (N), the user's
    and the payloads'; f_payload_world_n: the payloads' part. tau_applied_nm: the actuator
    torque after saturation; saturated: which joints hit their limit during the last tick.
    contact_force_n: the largest contact force (N) on each part of the robot during the
    last tick, [base, the seven links, the handle] (None: a plant without contact).
    """

    t_s: float
    q: np.ndarray
    dq: np.ndarray
    f_ext_world_n: np.ndarray
    f_payload_world_n: np.ndarray
    tau_applied_nm: np.ndarray
    saturated: np.ndarray
    contact_force_n: np.ndarray | None = None


class Plant(RobotDriver):
    """A simulated robot: read and commanded as a driver is, and besides, ``step`` (the
    physics one control period on under the last command, what time does to a real
    robot) and ``truth`` (what no sensor of the controller gives), which the simulation
    runner (:mod:`wmm_qp.runtime.simulation`) calls between ticks."""

    saturation_ticks: np.ndarray  # (7,) control ticks during which each joint saturated

    @abstractmethod
    def step(self) -> None:
        """Advance one control period under the last command."""

    @abstractmethod
    def truth(self) -> PlantTruth:
        """The ground truth at the present instant (the next reading's)."""
