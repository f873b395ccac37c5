"""The built-in constraints of the stack, in velocity units: joint position, joint speed,
joint and wheel acceleration, joint torque (quasi-static, and the acceleration torque of
a command change), and the clearance to obstacles and between the robot's own links; any
mink limit (``MinkLimit``)."""

from wmm_qp.control.constraints.acceleration_torque import AccelerationTorqueLimit
from wmm_qp.control.constraints.collision import CollisionAvoidance
from wmm_qp.control.constraints.joint_acceleration import JointAccelerationLimit
from wmm_qp.control.constraints.joint_position import JointPositionLimit
from wmm_qp.control.constraints.joint_speed import JointSpeedLimit
from wmm_qp.control.constraints.load_envelope import LoadEnvelope
from wmm_qp.control.constraints.mink_limit import MinkLimit
from wmm_qp.control.constraints.torque import TorqueLimit
from wmm_qp.control.constraints.wheel_acceleration import WheelAccelerationLimit
from wmm_qp.control.constraints.wheel_speed import WheelSpeedLimit

__all__ = [
    "AccelerationTorqueLimit",
    "CollisionAvoidance",
    "JointAccelerationLimit",
    "JointPositionLimit",
    "JointSpeedLimit",
    "LoadEnvelope",
    "MinkLimit",
    "TorqueLimit",
    "WheelAccelerationLimit",
    "WheelSpeedLimit",
]
