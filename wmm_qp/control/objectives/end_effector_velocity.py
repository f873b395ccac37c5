"""The primary objective: the end effector follows the reference twist dx_r of eq. 3.

dx_r = [v_r; w_r] (6, world frame, m/s and rad/s), formed from the target pose:

- v_r = dx_d + K_x (x_d - x)                 (eq. 3; x, x_d in m, world frame)
- w_r = K_rot log(R_d R^T)                   (a P hold of the orientation R_d, sec. 4.1)

log(R_d R^T) is the world-frame rotation vector taking R to R_d: with dR/dt = [w]x R
and w = K_rot log(R_d R^T) the orientation error decays at the rate K_rot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from wmm_qp.control.config import EE_SHARED_LEVEL_WEIGHT
from wmm_qp.control.stack.objective import Objective
from wmm_qp.options import CheckedOptions, option


class EndEffectorVelocity(Objective):
    """W J(q) dq = W dx_t: rows (W J, W dx_t), 6 of them, W = diag(1, 1, w_z, 1, 1, 1), J
    the Jacobian of its frame (``frame``; the robot file's end effector by default).

    dx_t = [v; w] (m/s, rad/s) is its target twist in the world frame at the frame's
    origin (zero until set). Its target is a pose and a feed-forward velocity
    (``set_target``); :meth:`twist_at` forms eq. 3's dx_r from it at the frame's pose,
    with its gains ``K_x`` and ``K_rot``. On the end effector it follows the admittance:
    the run sets the admittance's pose each tick and hands the controller the twist this
    objective forms, which the controller sets as its target (``follows_reference``).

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
        K_x: float = option(10.0, "closed-loop gain of eq. 3, position", unit="1/s", positive=True)
        K_rot: float = option(10.0, "orientation hold gain", unit="1/s", positive=True)

    def __init__(self, robot, options: Options | None = None, weight: float | None = None):
        super().__init__(weight)
        self.options = options or self.Options()
        self.vertical_weight = float(self.options.vertical_weight)
        self.frame = self.options.frame or None
        if self.frame is not None and not robot.pin_model.existFrame(self.frame):
            raise ValueError(f"frame: no frame {self.frame!r} in the robot model")
        self.follows_reference = self.frame in (None, robot.params.ee_frame)
        self.K_x = float(self.options.K_x)
        self.K_rot = float(self.options.K_rot)
        self.twist_world = np.zeros(6)
        self.x_d_world_m: np.ndarray | None = None
        self.R_d: np.ndarray | None = None
        self.v_d_world_m_s: np.ndarray | None = None
        self._twist = np.zeros(6)

    def set_target(
        self,
        x_d_world_m: np.ndarray,
        R_d: np.ndarray,
        v_d_world_m_s: np.ndarray | None = None,
    ) -> None:
        """The target pose (x_d: 3, m, world; R_d: 3x3, world <- frame) and the
        feed-forward velocity dx_d (3, m/s, world; None: zero) of eq. 3."""
        self.x_d_world_m = np.asarray(x_d_world_m, dtype=float)
        self.R_d = np.asarray(R_d, dtype=float)
        self.v_d_world_m_s = v_d_world_m_s

    def twist_at(self, x_world_m: np.ndarray, R_world: np.ndarray) -> np.ndarray:
        """eq. 3's dx_r (6, world [v; w], m/s and rad/s) at the frame's pose (x, R)
        towards the target pose; ValueError before ``set_target``."""
        if self.x_d_world_m is None:
            raise ValueError(f"{self.name}: no target pose (set_target first)")
        out = self._twist
        out[:3] = self.K_x * (self.x_d_world_m - x_world_m)
        if self.v_d_world_m_s is not None:
            out[:3] += self.v_d_world_m_s
        out[3:] = self.K_rot * pin.log3(self.R_d @ R_world.T)
        return out.copy()

    def set_twist(self, twist_world: np.ndarray) -> None:
        """The target twist dx_t this tick (6, world [v; w], m/s and rad/s; kept, not
        copied): the one :meth:`twist_at` formed, or a twist of the caller's."""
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
