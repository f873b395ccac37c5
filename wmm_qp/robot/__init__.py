"""The robot: its model (MuJoCo and pinocchio from one MJCF file), the mecanum base, the
joints' friction model and the interface a robot (simulated or real) offers the loop."""

from wmm_qp.paths import DEFAULT_ROBOT, ROBOTS_DIR
from wmm_qp.robot.model import N_ARM, N_BASE, N_WHEELS, RobotModel, RobotParams, load_robot

__all__ = [
    "DEFAULT_ROBOT",
    "N_ARM",
    "N_BASE",
    "N_WHEELS",
    "ROBOTS_DIR",
    "RobotModel",
    "RobotParams",
    "load_robot",
]
