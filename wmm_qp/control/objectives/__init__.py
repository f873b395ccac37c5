"""mink-style tasks of the redundancy resolution, on a shared per-tick configuration."""

from wmm_qp.control.objectives.configuration import WmmConfiguration
from wmm_qp.control.objectives.end_effector_velocity import EndEffectorVelocityTask
from wmm_qp.control.objectives.feae_task import FeaeTask
from wmm_qp.control.objectives.torque_headroom import TorqueHeadroomTask

__all__ = ["EndEffectorVelocityTask", "FeaeTask", "TorqueHeadroomTask", "WmmConfiguration"]
