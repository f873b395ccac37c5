"""What the controller's loop drives: a robot that is read and commanded.

A real robot's driver implements :class:`RobotDriver`; the simulators implement it too,
and add what only a simulator can give (stepping, ground truth: :class:`wmm_qp.sim.Plant`).
The timing contract a driver meets is in docs/design.md, section 5 ("The robot's timing").
"""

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


class RobotDriver(ABC):
    """A robot the loop drives: ``reset`` once, then per control period ``read`` and
    ``command``.

    Timing (docs/design.md, section 5): tick i's ``read`` returns the sample taken at the
    start of period i, t_i = i T (T = ``period_s``), stamped with its time; it blocks
    until that sample exists (a driver paces the loop; a simulator has it at once). A
    sample whose stamp does not advance past the last one is refused as stale by the loop
    (:class:`wmm_qp.runtime.guard.SensorGuard`), a non-finite one likewise. ``command``
    comes before the period ends; the robot holds the last command until the next one
    (the loop holds still on a refused reading by sending a braking command, never by
    sending nothing). A command missing its period leaves the previous one in force.
    """

    period_s: float  # the control period T (s) the robot samples and takes commands at

    @abstractmethod
    def reset(self, q0: np.ndarray) -> None:
        """Bring the robot to rest at q0 (10: homing) and clear its counters and clock."""

    @abstractmethod
    def read(self) -> SensorReading:
        """The sample of this control period (blocks until it is taken)."""

    @abstractmethod
    def command(self, u: np.ndarray) -> None:
        """Set the velocity command u (11): wheel speeds (rad/s) then arm joint rates
        (rad/s), held until the next command."""
