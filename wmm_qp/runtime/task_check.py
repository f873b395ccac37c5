"""The checks of a task that need more than its file: the robot's model (a start within
the joints' limits and clear of every obstacle, a force on a body the arm moves), the
installed QP backends and the stack's element types. They run where a run is built
(:func:`wmm_qp.runtime.run.run_task`) and for ``wmm-qp run --check``, before anything is
written; each refusal is the one-line :class:`~wmm_qp.errors.TaskFileError` naming the
task file and the dotted key. Reading a task file (:func:`wmm_qp.task.load_task`) loads
none of what these import.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from wmm_qp.errors import RobotFileError, TaskFileError, WmmError
from wmm_qp.robot.params import RobotParams
from wmm_qp.sim.forces import HANDLE
from wmm_qp.task import Task


def check_task(task: Task) -> Task:
    """``task`` checked against its robot's model, the installed backends and the stack's
    types; returned with its declared stack's options converted as each type declares
    them (:func:`wmm_qp.control.stack_spec.resolve_stack`)."""
    where = task.path or "<overrides>"
    try:
        robot = RobotParams.load(task.robot_file)
        _check_joint_limits(task, robot, where)
        _check_bodies(task, robot, where)
    except RobotFileError as exc:
        raise TaskFileError(where, "robot", str(exc)) from exc
    if task.obstacles:
        _check_start_clear(task, robot, where)
    _check_solver(task.controller.solver, where)
    from wmm_qp.control.stack_spec import StackSpec, resolve_stack

    if isinstance(task.stack, StackSpec):  # a Stack built in Python is checked as it is made
        task = dataclasses.replace(task, stack=resolve_stack(task.stack, where))
    return task


def _check_joint_limits(task: Task, robot: RobotParams, where: object) -> None:
    model = _mj_model(robot.mjcf_path)
    for k, name in enumerate((*robot.base_joints, *robot.arm_joints)):
        try:
            j = model.joint(name).id
        except KeyError:
            continue  # the robot model's own check names it
        lo, hi = model.jnt_range[j]
        if model.jnt_limited[j] and not (lo - 1e-9 <= task.q0[k] <= hi + 1e-9):
            raise TaskFileError(where, "q0", f"entry {k} ({name}) is {task.q0[k]:g}, outside"
                                f" its limits [{lo:g}, {hi:g}]: no robot starts there")  # fmt: skip


def _check_bodies(task: Task, robot: RobotParams, where: object) -> None:
    """Every force segment's body is the handle or a body the arm's joints move."""
    named = [(i, s.body) for i, s in enumerate(task.forces.segments)
             if s.body not in (HANDLE, robot.handle_body)]  # fmt: skip
    if not named:
        return
    bodies = _arm_bodies(robot)
    for i, body in named:
        if body not in bodies:
            raise TaskFileError(where, f"forces[{i}].body", f"unknown body {body!r}; valid"
                                f" choices: {', '.join(bodies)}")  # fmt: skip


def _check_solver(name: str, path: object) -> None:
    """The ``[controller] solver`` must be an installed backend (``wmm-qp solvers``)."""
    from wmm_qp.control.qp import available_solvers

    choices = available_solvers()
    if name not in choices:
        valid = ", ".join(choices)
        reason = f"unknown QP solver {name!r}; valid choices: {valid}"
        raise TaskFileError(path, "controller.solver", reason)


def _arm_bodies(robot: RobotParams) -> tuple[str, ...]:
    """The names of the bodies the arm's joints move (where a force can act: the base is
    kinematic), from the robot's model file."""
    m = _mj_model(robot.mjcf_path)
    arm = {m.joint(name).id for name in robot.arm_joints}
    out = []
    for b in range(1, m.nbody):
        chain, moved = b, False
        while chain > 0 and not moved:
            adr, n = m.body_jntadr[chain], m.body_jntnum[chain]
            moved = any(j in arm for j in range(adr, adr + n))
            chain = m.body_parentid[chain]
        if moved:
            out.append(m.body(b).name)
    return tuple(out)


def _check_start_clear(task: Task, robot: RobotParams, where: object) -> None:
    from wmm_qp.robot.clearance import ClearanceScene

    try:
        scene = ClearanceScene(robot, task.obstacles, margin_m=0.0, self_margin_m=0.0)
    except WmmError as exc:
        raise TaskFileError(where, "obstacles", str(exc)) from exc
    c = scene.contacts(task.q0)
    hits = [i for i in range(len(c)) if not c.is_feature[i] and c.dist_m[i] < 0.0]
    if not hits:
        return
    worst: dict[str, tuple[float, str]] = {}
    for i in hits:
        robot_geom, obstacle = scene.pair_name(c, i).split("|")
        depth = -float(c.dist_m[i])
        if depth > worst.get(obstacle, (0.0, ""))[0]:
            worst[obstacle] = (depth, robot_geom)
    names = [o.name for o in task.obstacles]
    name = max(worst, key=lambda n: worst[n][0])
    depth, geom = worst[name]
    others = f" (and {len(worst) - 1} more obstacles)" if len(worst) > 1 else ""
    raise TaskFileError(where, f"obstacles[{names.index(name)}]",
                        f"{name!r} overlaps the robot at its start: {geom} is {depth:.3g} m"
                        f" inside it{others}; no robot starts there")  # fmt: skip


_MJ_MODELS: dict[tuple[str, float], Any] = {}


def _mj_model(mjcf: Path):
    """The robot's MuJoCo model (joint limits, bodies), loaded once per file version."""
    import mujoco

    try:
        key = (str(mjcf), mjcf.stat().st_mtime)
    except OSError as exc:
        raise RobotFileError(mjcf, "model file not found") from exc
    if key not in _MJ_MODELS:
        try:
            _MJ_MODELS[key] = mujoco.MjModel.from_xml_path(str(mjcf))
        except ValueError as exc:
            raise RobotFileError(mjcf, f"MuJoCo cannot load it: {exc}") from exc
    return _MJ_MODELS[key]


def check_build(task: Task) -> None:
    """``task``'s controller built on its robot's model, for ``wmm-qp run --check``: what
    only the built stack can tell (a stack element's frame the model has not, a cost of the
    wrong length) refused as the run would refuse it (WmmError naming the element)."""
    if task.mode == "hold":
        return
    from wmm_qp.control.factory import make_controller
    from wmm_qp.robot import RobotModel

    robot = RobotModel(task.robot_file)
    make_controller(task.controller, task.feae, robot, task.control_dt_s, stack=task.stack,
                    obstacles=task.obstacles)  # fmt: skip
