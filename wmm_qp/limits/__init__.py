"""Velocity-level limits (mink ``Limit`` subclasses): joint position, joint speed,
wheel speed and acceleration, joint torque (quasi-static, and the acceleration torque of
a command change)."""

from wmm_qp.limits.acceleration_torque import AccelerationTorqueLimit
from wmm_qp.limits.joint_position import JointPositionLimit
from wmm_qp.limits.joint_speed import JointSpeedLimit
from wmm_qp.limits.limit import BoxLimit, VelocityLimit
from wmm_qp.limits.torque import TorqueLimit
from wmm_qp.limits.wheel_acceleration import WheelAccelerationLimit
from wmm_qp.limits.wheel_speed import WheelSpeedLimit

__all__ = [
    "AccelerationTorqueLimit",
    "BoxLimit",
    "JointPositionLimit",
    "JointSpeedLimit",
    "TorqueLimit",
    "VelocityLimit",
    "WheelAccelerationLimit",
    "WheelSpeedLimit",
]
