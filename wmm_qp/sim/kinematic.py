"""The kinematic plant: q integrated with the commanded velocity on the robot model.

No dynamics, no forces, exact sensors: what the FEAE reconfiguration of paper sec. 4.2
runs on (task ``mode = "kinematic"``). Its truth has no torques and no forces (NaN)."""

from __future__ import annotations

import numpy as np

from wmm_qp.robot.interface import SensorReading
from wmm_qp.sim.plant import Plant, PlantTruth


class KinematicPlant(Plant):
    """q_(k+1) = q_k + dt dq(u_k, q_k) (dq from the wheel-space command through P(q_b))."""

    def __init__(self, robot, q0: np.ndarray, control_dt_s: float) -> None:
        if not (np.isfinite(control_dt_s) and control_dt_s > 0):
            raise ValueError(f"control_dt_s must be positive, got {control_dt_s!r}")
        self.robot = robot
        self.period_s = float(control_dt_s)
        self._nan_arm = np.full(robot.n_arm, np.nan)
        self._nan3 = np.full(3, np.nan)
        self.reset(q0)

    def reset(self, q0: np.ndarray) -> None:
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (self.robot.nq,) or not np.isfinite(q0).all():
            raise ValueError(f"q0 must be {self.robot.nq} finite numbers")
        self.q = q0.copy()
        self.dq = np.zeros(self.robot.nq)
        self.ticks = 0
        self.t_s = 0.0
        self.saturation_ticks = np.zeros(self.robot.n_arm, dtype=int)

    def read(self) -> SensorReading:
        return SensorReading(self.t_s, self.q.copy(), self.dq.copy(), np.zeros(self.robot.n_arm))

    def command(self, u: np.ndarray) -> None:
        u = np.asarray(u, dtype=float)
        if not np.isfinite(u).all():
            raise ValueError("command must be finite")
        self.dq = self.robot.wheel_to_joint_velocity(u, self.q)

    def step(self) -> None:
        self.q = self.q + self.dq * self.period_s
        self.ticks += 1
        self.t_s = self.ticks * self.period_s

    def truth(self) -> PlantTruth:
        nan3, nan_arm = self._nan3, self._nan_arm
        return PlantTruth(self.t_s, self.q.copy(), self.dq.copy(), nan3, nan3, nan_arm, nan_arm)
