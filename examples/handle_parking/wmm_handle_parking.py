"""A custom objective for wmm_qp: bring the cane's handle to a parking pose, on any frame."""

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from wmm_qp.control.stack import Objective
from wmm_qp.options import CheckedOptions, option


class HandlePose(Objective):
    """J_f dq = K [p_t - p_f; log(R_t R_f^T)] (6 rows, world): the frame ``frame`` moves
    to the target pose at the rate K, its error decaying as exp(-K t)."""

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        frame: str = option("handle", "the frame to park")
        position_world_m: tuple = option((0.6, 0.0, 0.8), "target position", unit="m")
        gain: float = option(2.0, "rate K of the approach", unit="1/s", positive=True)

    def __init__(self, robot, options=None, weight=None):
        super().__init__(weight)
        self.options = options or self.Options()
        self.set_target(np.array(self.options.position_world_m), np.eye(3))

    def set_target(self, position_world_m, rotation_world):
        self.position_world_m, self.rotation_world = position_world_m, rotation_world

    def rows(self, configuration):
        frame, gain = self.options.frame, self.options.gain
        b = np.empty(6)
        b[:3] = gain * (self.position_world_m - configuration.frame_position_world_m(frame))
        rot = configuration.frame_rotation(frame)
        b[3:] = gain * pin.log3(self.rotation_world @ rot.T)
        return configuration.frame_jacobian(frame), b
