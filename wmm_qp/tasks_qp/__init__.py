"""mink-style tasks of the redundancy resolution, on a shared per-tick configuration."""

from wmm_qp.tasks_qp.configuration import WmmConfiguration
from wmm_qp.tasks_qp.end_effector_velocity import EndEffectorVelocityTask
from wmm_qp.tasks_qp.feae_task import FeaeTask
from wmm_qp.tasks_qp.torque_headroom import TorqueHeadroomTask

__all__ = ["EndEffectorVelocityTask", "FeaeTask", "TorqueHeadroomTask", "WmmConfiguration"]
