"""mink's tasks and limits in wmm_qp's strict levels, from Python.

Level 1: the handle 10 cm forward and 5 cm down, its orientation kept (mink.FrameTask).
Level 2: the arm toward the robot file's FEAE configuration (mink.PostureTask), in what
level 1 leaves free: it cannot slow level 1 down. On every level: mink's configuration
limit and self-collision limit, and our joint-speed bound. The loop integrates each
command on the robot's kinematic model (q += dq dt) and prints each level's error.

    python examples/mink_stack/mink_stack.py

The same stack from a task file, closed loop on the simulated robot with the admittance
as level 1: examples/mink_stack/mink_cane.toml.
"""

from __future__ import annotations

import mink
import numpy as np

from wmm_qp.control.constraints import JointSpeedLimit, MinkLimit
from wmm_qp.control.mink_configuration import mink_model
from wmm_qp.control.objectives import MinkTask
from wmm_qp.control.stack import Stack
from wmm_qp.robot import RobotModel
from wmm_qp.testing import make

ARM_ONLY = [0.0, 0.0, 0.0] + [1.0] * 7  # a posture cost on the arm's joints, not the base
DT_S = 0.01  # the control period (s): mink's step


def main(duration_s: float = 3.0) -> tuple[float, float]:
    """Run the stack; (the handle's position error, the arm's posture error) at the end."""
    robot = RobotModel()
    model = mink_model(robot)  # the robot file's model; its [collision] geoms may collide
    q = robot.q0.copy()

    hand = mink.FrameTask("end_effector", "body", position_cost=1.0, orientation_cost=0.5,
                          gain=0.05)  # fmt: skip
    start = mink.Configuration(model, q).get_transform_frame_to_world("end_effector", "body")
    hand.set_target(mink.SE3.from_translation(np.array([0.10, 0.0, -0.05])) @ start)
    posture = mink.PostureTask(model, cost=ARM_ONLY, gain=0.02)
    posture.set_target(robot.params.configuration("q_feae"))
    self_pairs = [([a], [b]) for a, b in robot.params.self_pairs]
    self_clear = mink.CollisionAvoidanceLimit(
        model, self_pairs, minimum_distance_from_collisions=0.02
    )

    stack = Stack(
        levels=[[MinkTask(robot, hand, dt_s=DT_S)], [MinkTask(robot, posture, dt_s=DT_S)]],
        constraints=[
            MinkLimit(robot, mink.ConfigurationLimit(model)),
            MinkLimit(robot, self_clear),
            JointSpeedLimit(robot),
        ],
    )
    ctrl = make("hqp", solver="daqp-hier", stack=stack, dt_s=DT_S)
    configuration = mink.Configuration(model)
    for tick in range(int(round(duration_s / ctrl.dt_s)) + 1):
        configuration.update(q)
        hand_m = np.linalg.norm(hand.compute_error(configuration)[:3])
        posture_rad = np.linalg.norm(posture.compute_error(configuration)[3:])
        if tick % 50 == 0:
            print(f"t {tick * ctrl.dt_s:4.1f} s  handle {hand_m * 1e3:6.2f} mm  "
                  f"posture {posture_rad:5.3f} rad")  # fmt: skip
        q = q + ctrl.step(q, np.zeros(6), np.zeros(3)).dq * ctrl.dt_s
    return hand_m, posture_rad


if __name__ == "__main__":
    main()
