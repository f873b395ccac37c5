"""The built-in objectives of the stack: the end effector's twist, FEAE, the torque
headroom, a posture and joint centring; any mink task (``MinkTask``)."""

from wmm_qp.control.objectives.end_effector_velocity import EndEffectorVelocity
from wmm_qp.control.objectives.feae import FeaeClimb, FeaeVelocity
from wmm_qp.control.objectives.joint_centring import JointCentring
from wmm_qp.control.objectives.mink_task import MinkTask
from wmm_qp.control.objectives.posture import Posture
from wmm_qp.control.objectives.torque_headroom import TorqueHeadroom

__all__ = [
    "EndEffectorVelocity",
    "FeaeClimb",
    "FeaeVelocity",
    "JointCentring",
    "MinkTask",
    "Posture",
    "TorqueHeadroom",
]
