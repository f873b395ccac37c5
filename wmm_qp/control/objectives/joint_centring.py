"""The limited joints toward the middle of their ranges."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.control.stack.objective import Objective
from wmm_qp.options import CheckedOptions, option


class JointCentring(Objective):
    """For each joint i with position limits [lo_i, hi_i], mid m_i and half-range r_i:

        dq_i / r_i = K (m_i - q_i) / r_i

    (one row per limited joint): each joint's error counts as a fraction of its range, so
    a joint with a short range is not sacrificed for one with a long range."""

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        gain: float = option(1.0, "rate K at which the joints approach mid-range", unit="1/s",
                             positive=True)  # fmt: skip

    def __init__(self, robot, options: Options | None = None, weight: float | None = None):
        super().__init__(weight)
        self.options = options or self.Options()
        self.gain = float(self.options.gain)
        limited = np.flatnonzero(np.isfinite(robot.q_lower) & np.isfinite(robot.q_upper))
        self.joints = limited
        self.mid = 0.5 * (robot.q_lower[limited] + robot.q_upper[limited])
        self._inv_r = 2.0 / (robot.q_upper[limited] - robot.q_lower[limited])
        self._A = np.zeros((limited.size, robot.nq))
        self._A[np.arange(limited.size), limited] = self._inv_r

    def rows(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        return self._A, self.gain * (self.mid - configuration.q[self.joints]) * self._inv_r

    def distance(self, q: np.ndarray) -> float:
        """||(q_i - m_i) / r_i|| over the limited joints: how far from centred (-)."""
        return float(np.linalg.norm((np.asarray(q)[self.joints] - self.mid) * self._inv_r))
