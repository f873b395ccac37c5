"""The primary objective: the end effector follows the reference twist dx_r."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.control.config import EE_SHARED_LEVEL_WEIGHT
from wmm_qp.control.stack.objective import Objective
from wmm_qp.options import CheckedOptions, option


class EndEffectorVelocity(Objective):
    """W J(q) dq = W dx_t: rows (W J, W dx_t), 6 of them, W = diag(1, 1, w_z, 1, 1, 1), J
    the Jacobian of its frame (``frame``; the robot file's end effector by default).

    dx_t = [v; w] (m/s, rad/s) is its target twist in the world frame at the frame's
    origin (``set_target``; zero until set). On the end effector it follows the
    admittance: the controller sets eq. 3's reference twist
    (:mod:`wmm_qp.control.reference`) as its target each tick (``follows_reference``).

    Its default weight is wqp's, 1e4: in a level it shares (``[["ee_velocity", "feae"]]``)
    the handle's motion then dominates, as the cane's primary task must. At weight 1
    against FEAE's 1 the level traded it away: the handle sank 24 cm in 30 s of a
    push-free stand. In a level of its own the weight changes nothing.

    The vertical row is scaled by ``vertical_weight`` (w_z): where the bounds forbid the
    twist (a base stopped by the surroundings, the arm at its load envelope) the level's
    least squares trades the rows against each other, and the vertical is the axis that
    carries the user: at w_z = 1 the arm bought horizontal progress with height (the
    handle rose 17 mm over a low table while the lead pushed on). Where the twist is met,
    w_z changes nothing."""

    default_weight = EE_SHARED_LEVEL_WEIGHT

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        vertical_weight: float = option(
            10.0, "scale of the vertical row against the others where the twist cannot be"
            " met", positive=True,
        )  # fmt: skip
        frame: str = option("", "the frame whose twist it sets; empty: the end effector")

    def __init__(self, robot, options: Options | None = None, weight: float | None = None):
        super().__init__(weight)
        self.options = options or self.Options()
        self.vertical_weight = float(self.options.vertical_weight)
        self.frame = self.options.frame or None
        if self.frame is not None and not robot.pin_model.existFrame(self.frame):
            raise ValueError(f"frame: no frame {self.frame!r} in the robot model")
        self.follows_reference = self.frame in (None, robot.params.ee_frame)
        self.twist_world = np.zeros(6)

    def set_target(self, twist_world: np.ndarray) -> None:
        """The target twist dx_t (6, world [v; w], m/s and rad/s; kept, not copied)."""
        self.twist_world = twist_world

    def rows(self, configuration) -> tuple[np.ndarray, np.ndarray]:
        J, b = configuration.frame_jacobian(self.frame), self.twist_world
        if self.vertical_weight == 1.0:
            return J, b
        A = J.copy()
        A[2] *= self.vertical_weight
        b = b.copy()
        b[2] *= self.vertical_weight
        return A, b

    def error(self, configuration, dq: np.ndarray) -> np.ndarray:
        """J dq - dx_t (6, m/s and rad/s), whatever the rows' scaling."""
        return configuration.frame_jacobian(self.frame) @ dq - self.twist_world
