"""A custom objective for wmm_qp: the base turns to face the direction the user leads it."""

from dataclasses import dataclass

import numpy as np

from wmm_qp.control.stack import Objective
from wmm_qp.options import CheckedOptions, option


class BaseHeading(Objective):
    """dtheta_b = K wrap(atan2(v_y, v_x) - theta_b), v the reference's horizontal velocity:
    one row on the base's yaw rate, none while the lead is slower than ``min_speed_m_s``."""

    follows_reference = True  # the controller gives it the admittance's twist each tick

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        gain: float = option(1.0, "turn rate per rad of heading error", unit="1/s", positive=True)
        min_speed_m_s: float = option(0.01, "slower leads leave the heading", unit="m/s",
                                      positive=True)  # fmt: skip

    def __init__(self, robot, options=None, weight=None):
        super().__init__(weight)
        self.options = options or self.Options()
        self._A = np.zeros((1, robot.nq))
        self._A[0, 2] = 1.0  # q = [x_b, y_b, theta_b, q_1..q_7]
        self.lead = np.zeros(6)

    def set_twist(self, twist_world):
        self.lead = twist_world

    def rows(self, configuration):
        v = self.lead[:2]
        if np.hypot(v[0], v[1]) < self.options.min_speed_m_s:
            return self._A[:0], np.zeros(0)
        error = np.arctan2(v[1], v[0]) - configuration.q[2]
        error = (error + np.pi) % (2.0 * np.pi) - np.pi  # the short way round
        return self._A, np.array([self.options.gain * error])
