"""The arm toward a reference configuration (a posture), e.g. a third level of the stack."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.control.stack.objective import Objective
from wmm_qp.options import option


class Posture(Objective):
    """dq_m = K (q_ref,m - q_m) on the seven arm joints (7 rows, rad/s).

    q_ref is a named configuration of the robot file (``configuration``); a continuous
    joint's error is wrapped to (-pi, pi], the short way round."""

    @dataclass(frozen=True)
    class Options:
        gain: float = option(1.0, "rate K at which the joints approach q_ref", unit="1/s",
                             positive=True)  # fmt: skip
        configuration: str = option("q0", "the robot file's configuration to approach")

    def __init__(
        self, robot, gain: float = 1.0, configuration: str = "q0", weight: float = 1.0
    ) -> None:
        super().__init__(weight)
        if not (np.isfinite(gain) and gain > 0):
            raise ValueError(f"gain must be positive, got {gain!r}")
        self.gain = float(gain)
        nb = robot.n_base
        self.q_ref = robot.params.configuration(configuration)[nb:]
        self._continuous = ~np.isfinite(robot.q_upper[nb:])
        self._nb = nb
        self._A = np.zeros((robot.n_arm, robot.nq))
        self._A[:, nb:] = np.eye(robot.n_arm)

    def rows(self, state) -> tuple[np.ndarray, np.ndarray]:
        e = self.q_ref - state.q[self._nb :]
        c = self._continuous
        e[c] = np.mod(e[c] + np.pi, 2.0 * np.pi) - np.pi
        return self._A, self.gain * e
