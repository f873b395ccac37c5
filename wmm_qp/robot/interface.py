"""What a plant (simulated or real) offers the control loop: read state, send command."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SensorReading:
    """What the robot's sensors report at time ``t_s`` (s): all the controller may see.

    q (10): [x_b, y_b, theta_b, q_1..q_7] (m, rad); dq (10): their rates (m/s, rad/s);
    tau_m_nm (7): the joint-torque sensors (the torque the actuators apply), noisy.
    """

    t_s: float
    q: np.ndarray
    dq: np.ndarray
    tau_m_nm: np.ndarray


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


class Plant(ABC):
    """A robot the loop drives: ``reset``, then per tick ``read``, ``command``, ``step``.

    A real robot driver implements the same four methods (its ``step`` waits for the next
    control period); ``truth`` is what only a simulator (or an F/T sensor) can give.
    """

    saturation_ticks: np.ndarray  # (7,) control ticks during which each joint saturated

    @abstractmethod
    def reset(self, q0: np.ndarray) -> None:
        """Place the robot at rest at q0 (10) and clear the counters."""

    @abstractmethod
    def read(self) -> SensorReading:
        """The current sensor readings."""

    @abstractmethod
    def command(self, u: np.ndarray) -> None:
        """Set the velocity command u (11): wheel speeds (rad/s) then arm joint rates (rad/s)."""

    @abstractmethod
    def step(self) -> None:
        """Advance one control period under the last command."""

    def truth(self) -> PlantTruth:
        raise NotImplementedError(f"{type(self).__name__} has no ground truth")
