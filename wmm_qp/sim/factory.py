"""The MuJoCo plant from a task (or its parts)."""

from __future__ import annotations

from typing import Any

import numpy as np

from wmm_qp.robot import RobotModel
from wmm_qp.sim.config import PlantConfig, RealismConfig
from wmm_qp.sim.forces import ForceSchedule
from wmm_qp.sim.mujoco_plant import MujocoPlant


def make_plant(
    task: Any = None,
    *,
    robot: RobotModel | None = None,
    q0: np.ndarray | None = None,
    plant_cfg: PlantConfig | None = None,
    realism_cfg: RealismConfig | None = None,
    forces: ForceSchedule | None = None,
    control_dt_s: float | None = None,
    obstacles=None,
) -> MujocoPlant:
    """The MuJoCo plant, from a :class:`~wmm_qp.task.Task` and/or its parts.

    ``robot`` is the TRUE model (default: the task's robot file). Parts given explicitly
    override the task's.
    """
    if robot is None:
        robot = RobotModel(task.robot_file) if task is not None else RobotModel()
    if task is not None:
        q0 = task.q0 if q0 is None else q0
        plant_cfg = plant_cfg or task.plant
        realism_cfg = realism_cfg or task.realism
        forces = forces if forces is not None else task.forces
        control_dt_s = control_dt_s or task.control_dt_s
        obstacles = task.obstacles if obstacles is None else obstacles
    return MujocoPlant(
        robot,
        robot.q0 if q0 is None else q0,
        plant_cfg,
        realism_cfg,
        forces,
        control_dt_s or 0.01,
        obstacles or (),
    )
