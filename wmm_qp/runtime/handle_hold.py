"""The watchdog's hold: the handle stopped where it is while the joints come to rest.

A hold that brakes every joint along its last command (the braking command,
:meth:`wmm_qp.control.controller.Controller.brake`) keeps the arm on the path it was
taking. The watchdog trips where the handle sinks under a load the arm is reconfiguring
for (the arm then moves at up to its speed limit in the end effector's null space), and
along that path the handle went on sinking while the joints decelerated: 9 cm in 0.3 s
of a stumble at 100 N, with no joint at its torque bound.

This hold solves a stack of its own, on the run's backend with every one of the run's
constraints (torque, acceleration, envelope, collision): level 1 the handle still (the
end-effector objective with a zero twist), level 2 the arm at rest (dq_m = 0). The joints
decelerate inside their acceleration bounds, and the handle's motion stops as far as the
bounds allow. The fastest joint never speeds up: a solve that would (a torque row that
the load breaks asks a recovery motion) and a solve that fails give way to the braking
command, so the arm comes to rest and the servos hold it stiff. At every tick the handle
moves no more than under the brake from the same state (the brake's command is one the
hold's first level could choose). Measured on the fall-risk family's heavy stumbles
(about 100 N on an arm rated for 80 N): the sink after the trip went from 5-9 cm to 2-4 cm.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from wmm_qp.status import FALLBACK

_SPEED_TOL_RAD_S = 1e-3  # rad/s: the solver's noise on a joint at rest


class HandleHold:
    """``start(controller)`` when the watchdog trips; ``command(q, f, tau_m)`` on each
    held tick; ``hand_back(controller)`` when it releases (the run's controller goes on
    from the hold's last command)."""

    def __init__(self, controller, dt_s: float) -> None:
        from wmm_qp.control.factory import make_controller
        from wmm_qp.control.objectives.arm_path import ArmPath
        from wmm_qp.control.objectives.end_effector_velocity import EndEffectorVelocity
        from wmm_qp.control.stack import Stack

        robot = controller.robot
        self.robot = robot
        self.handle = EndEffectorVelocity(robot)
        self.rest = ArmPath(robot)
        stack = Stack([[self.handle], [self.rest]], list(controller.stack.constraints))
        cfg = dataclasses.replace(controller.cfg, kind="hqp")
        self.controller = make_controller(cfg, controller.feae_cfg, robot, dt_s, stack=stack,
                                          backend=controller.backend)  # fmt: skip
        self._still = np.zeros(6)
        self.active = False

    @classmethod
    def for_run(cls, controller, dt_s: float) -> HandleHold | None:
        """The hold of a run whose controller solves a stack; None for pinv (its
        watchdog brakes)."""
        if controller is None or controller.kind == "pinv":
            return None
        return cls(controller, dt_s)

    def start(self, controller) -> None:
        """The hold begins after ``controller``'s last command."""
        self.controller.take_over(controller)
        self.active = True

    def command(self, q: np.ndarray, f_world_n: np.ndarray, tau_m_nm=None):
        """This held tick's ControlOutput (its status ``fallback`` where it braked)."""
        self.rest.set_path(q[self.robot.n_base :], np.zeros(self.robot.n_arm))
        ctrl, nb = self.controller, self.robot.n_base
        before = (ctrl.dq_prev, ctrl.wheel_speed_prev_rad_s)
        speed_before = float(np.max(np.abs(ctrl.dq_prev[nb:])))
        out = ctrl.step(q, self._still, f_world_n, tau_m_nm)
        # the arm only ever slows down: a solve that would speed its fastest joint up (a
        # torque row the load breaks asks a recovery) is replaced by the brake
        faster = float(np.max(np.abs(out.dq[nb:]))) > speed_before + _SPEED_TOL_RAD_S
        if out.status == FALLBACK or faster or not np.isfinite(out.u).all():
            ctrl.dq_prev, ctrl.wheel_speed_prev_rad_s = before
            out = ctrl.brake(q, f_world_n, tau_m_nm)
        return out

    def hand_back(self, controller) -> None:
        """The hold ends: ``controller`` goes on from the hold's last command."""
        controller.take_over(self.controller)
        self.active = False
