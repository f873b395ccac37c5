"""The arm along a path in time: a planned reconfiguration (the start out of a blind pose)."""

from __future__ import annotations

import numpy as np

from wmm_qp.control.stack.objective import Objective


class ArmPath(Objective):
    """dq_m = dq_ref + K (q_ref - q_m) on the seven arm joints (7 rows, rad/s): the
    reference's rate and a correction of the error at the rate K (``gain_per_s``). The
    reference is set each tick (``set_path``)."""

    def __init__(self, robot, gain_per_s: float = 10.0, weight: float | None = None) -> None:
        super().__init__(weight)
        if not gain_per_s > 0:
            raise ValueError(f"gain_per_s must be positive, got {gain_per_s!r}")
        self.gain_per_s = float(gain_per_s)
        self._nb = robot.n_base
        self._A = np.zeros((robot.n_arm, robot.nq))
        self._A[:, self._nb :] = np.eye(robot.n_arm)
        self.q_ref = np.zeros(robot.n_arm)
        self.dq_ref = np.zeros(robot.n_arm)

    def set_path(self, q_ref: np.ndarray, dq_ref: np.ndarray) -> None:
        """This tick's reference (7 each, rad and rad/s)."""
        self.q_ref, self.dq_ref = np.asarray(q_ref, float), np.asarray(dq_ref, float)

    def rows(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        e = self.q_ref - configuration.q[self._nb :]
        return self._A, self.dq_ref + self.gain_per_s * e
