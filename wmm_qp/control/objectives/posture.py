"""The arm toward a reference configuration (a posture), e.g. a third level of the stack."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.control.stack.objective import Objective
from wmm_qp.options import CheckedOptions, option


class Posture(Objective):
    """dq_m = K (q_ref,m - q_m) on the seven arm joints (7 rows, rad/s).

    q_ref is a named configuration of the robot file (``configuration``); a continuous
    joint's error is wrapped to (-pi, pi], the short way round."""

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        gain: float = option(1.0, "rate K at which the joints approach q_ref", unit="1/s",
                             positive=True)  # fmt: skip
        configuration: str = option("q0", "the robot file's configuration to approach")

    def __init__(self, robot, options: Options | None = None, weight: float | None = None):
        super().__init__(weight)
        self.options = options or self.Options()
        self.gain = float(self.options.gain)
        configuration = self.options.configuration
        nb = robot.n_base
        self.q_ref = robot.params.configuration(configuration)[nb:]
        self._continuous = ~np.isfinite(robot.q_upper[nb:])
        self._nb = nb
        self._A = np.zeros((robot.n_arm, robot.nq))
        self._A[:, nb:] = np.eye(robot.n_arm)

    def rows(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        e = self.q_ref - configuration.q[self._nb :]
        c = self._continuous
        e[c] = np.mod(e[c] + np.pi, 2.0 * np.pi) - np.pi
        return self._A, self.gain * e
