"""The objects a run is made of, built from a task: the controller's model (perturbed by
the task's realism knobs), the plant (MuJoCo, or the kinematic one), the observer, the
controller with its backend, and the fault injection the task asks for."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from wmm_qp.robot import RobotModel
from wmm_qp.task import Task


@dataclass
class Parts:
    robot: RobotModel  # what the controller and the observer believe (maybe wrong)
    plant: Any
    observer: Any | None
    controller: Any | None
    injector: Any | None


def build_parts(task: Task, robot_true: RobotModel, plant=None, backend=None) -> Parts:
    """The parts of a run of ``task``; ``plant`` / ``backend``: use these instead of the
    task's (a replay of recorded readings, a backend of one's own)."""
    from wmm_qp.control.factory import make_controller
    from wmm_qp.control.qp import make_backend
    from wmm_qp.estimation import make_observer
    from wmm_qp.robot.friction import FrictionParams
    from wmm_qp.sim import make_plant
    from wmm_qp.sim.kinematic import KinematicPlant
    from wmm_qp.sim.realism import perturbed_friction, perturbed_robot

    dt = task.control_dt_s
    kinematic = task.mode == "kinematic"
    # the controller and the observer only ever see this (possibly wrong) model
    robot = robot_true if kinematic else perturbed_robot(robot_true, task.realism)
    observer = None
    if plant is None and kinematic:
        plant = KinematicPlant(robot_true, task.q0, dt)
    elif plant is None:
        plant = make_plant(task, robot=robot_true)
    if not kinematic:
        friction_true = FrictionParams.from_config(task.plant) if task.plant.friction else None
        friction_est = (
            perturbed_friction(friction_true, task.realism) if friction_true is not None else None
        )
        observer = make_observer(task.observer, robot, dt, friction_est)
    injector = None
    if backend is None and task.mode != "hold" and task.controller.kind != "pinv":
        backend = make_backend(task.controller.solver)
    if task.faults.any:
        from wmm_qp.faults import FaultInjector, FaultyBackend, FaultyPlant

        injector = FaultInjector(task.faults)
        if task.faults.sensor_faults or task.faults.plant_faults:
            plant = FaultyPlant(plant, injector)
        if backend is not None and task.faults.solver_faults:
            backend = FaultyBackend(backend, injector)
    controller = None
    if task.mode != "hold":
        controller = make_controller(
            task.controller, task.feae, robot, dt, stack=task.stack, backend=backend,
            obstacles=task.obstacles,
        )  # fmt: skip
    return Parts(robot, plant, observer, controller, injector)
