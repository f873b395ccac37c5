"""wmm_qp: admittance control of a wheeled mobile manipulator used as a smart cane.

Kinematics and arm dynamics: :mod:`wmm_qp.robot`; the mecanum base: :mod:`wmm_qp.robot.mecanum`.
"""

from wmm_qp.errors import RobotFileError, SolverError, TaskFileError, UnknownChoiceError, WmmError
from wmm_qp.robot import DEFAULT_ROBOT, RobotModel, RobotParams, load_robot

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_ROBOT",
    "RobotFileError",
    "RobotModel",
    "RobotParams",
    "SolverError",
    "TaskFileError",
    "UnknownChoiceError",
    "WmmError",
    "load_robot",
]
