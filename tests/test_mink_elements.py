"""mink's tasks as objectives and mink's limits as constraints of our levels: the same
command as mink's solve_ik, strict levels, a collision limit that holds, task files."""

from __future__ import annotations

import re

import mink
import mujoco
import numpy as np
import pytest

from wmm_qp.control.constraints import (
    JointPositionLimit,
    JointSpeedLimit,
    MinkLimit,
    WheelSpeedLimit,
)
from wmm_qp.control.mink_configuration import mink_model
from wmm_qp.control.objectives import MinkTask
from wmm_qp.control.stack import Stack
from wmm_qp.errors import TaskFileError, WmmError
from wmm_qp.paths import PROJECT_DIR
from wmm_qp.testing import command_at, make, random_configuration

DT_S = 0.01
EXAMPLE = PROJECT_DIR / "examples" / "mink_stack"


@pytest.fixture(scope="module")
def model(wmm_robot):
    return mink_model(wmm_robot)


def _hand(model, q, offset_m, **costs) -> mink.FrameTask:
    """A FrameTask on the end effector toward its pose at q moved by offset_m (world)."""
    task = mink.FrameTask("end_effector", "body", **costs)
    pose = mink.Configuration(model, q).get_transform_frame_to_world("end_effector", "body")
    task.set_target(mink.SE3.from_translation(np.asarray(offset_m)) @ pose)
    return task


def _level(robot, tasks) -> list[MinkTask]:
    return [MinkTask(robot, t, dt_s=DT_S, name=f"task{i}") for i, t in enumerate(tasks)]


@pytest.mark.parametrize("solver", ["daqp-hier", "proxsuite"])
def test_a_level_of_mink_tasks_gives_the_command_of_mink_solve_ik(wmm_robot, model, solver):
    """solve_ik's damping d is a DampingTask of cost sqrt(d); our levels add the
    controller's regularisation r to the Hessian, which is solve_ik's damping r more."""
    rng = np.random.default_rng(3)
    damping = 1e-3
    for _ in range(3):
        q = random_configuration(wmm_robot, rng)
        hand = _hand(model, q, rng.normal(0, 0.05, 3), position_cost=1.0,
                     orientation_cost=0.5, lm_damping=0.1)  # fmt: skip
        posture = mink.PostureTask(model, cost=0.1)
        posture.set_target(wmm_robot.params.configuration("q_feae"))
        energy = mink.KineticEnergyRegularizationTask(cost=1e-4)  # a dense objective
        energy.set_dt(DT_S)
        tasks = [hand, posture, energy]
        damped = [*tasks, mink.DampingTask(model, cost=np.sqrt(damping))]
        ctrl = make("hqp", solver=solver, stack=Stack([_level(wmm_robot, damped)], []))
        ours = command_at(ctrl, q).dq
        reg = ctrl.cfg.regularisation
        theirs = mink.solve_ik(mink.Configuration(model, q), tasks, DT_S, "daqp",
                               damping=damping + reg, limits=[])  # fmt: skip
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-8)


def _residual(objective: MinkTask, ctrl, q, dq) -> float:
    A, b = objective.rows(ctrl.configuration_at(q, np.zeros(6), np.zeros(3)))
    return float(np.linalg.norm(A @ dq - b))


def test_a_strict_frame_task_keeps_its_optimum_under_a_posture_task(wmm_robot, model):
    """Level 2 moves the arm toward q_feae only where level 1 (the handle 2 cm away) keeps
    its optimum; one weighted level of the same two tasks gives level 1 up."""
    q = wmm_robot.q0.copy()
    frame = _hand(model, q, [0.02, 0.0, -0.02], position_cost=1.0, orientation_cost=1.0,
                  gain=0.05)  # fmt: skip
    hand = MinkTask(wmm_robot, frame, dt_s=DT_S)
    target = mink.PostureTask(model, cost=[0.0] * 3 + [1.0] * 7, gain=0.01)
    target.set_target(wmm_robot.params.configuration("q_feae"))
    posture = MinkTask(wmm_robot, target, dt_s=DT_S)
    bounds = [JointSpeedLimit(wmm_robot), WheelSpeedLimit(wmm_robot)]
    alone = make("hqp", stack=Stack([[hand]], bounds))
    strict = make("hqp", stack=Stack([[hand], [posture]], bounds))
    shared = make("hqp", stack=Stack([[hand, posture]], bounds))
    dq_1, dq_12, dq_w = (command_at(c, q).dq for c in (alone, strict, shared))
    r_1, r_1_under = _residual(hand, alone, q, dq_1), _residual(hand, strict, q, dq_12)
    assert abs(r_1_under - r_1) <= 1e-8
    assert _residual(hand, shared, q, dq_w) > 1e3 * max(r_1, 1e-8)
    r_2, r_2_under = _residual(posture, alone, q, dq_1), _residual(posture, strict, q, dq_12)
    assert r_2_under < 0.6 * r_2


def _distance(model, q, a: str, b: str) -> float:
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    geom_a, geom_b = model.geom(a).id, model.geom(b).id
    return mujoco.mj_geomDistance(model, data, geom_a, geom_b, 1.0, np.zeros(6))


def test_mink_collision_limit_keeps_the_handle_off_the_chassis(wmm_robot, model):
    """A FrameTask pulls the handle into the chassis; on the kinematic model the arm goes
    through it, with mink's collision limit on every level it stays clear. mink's limit
    lets a step close gain (d - d_min) / dt: gain = dt / 2 makes it a damper that stops."""
    pair = ("handle_grip", "chassis")
    inside = mink.SE3.from_translation(np.array([0.35, 0.0, -0.2]))

    def closest(with_limit: bool) -> float:
        hand = mink.FrameTask("end_effector", "body", position_cost=1.0, orientation_cost=0.0,
                              gain=0.1)  # fmt: skip
        hand.set_target(inside)
        constraints = [JointPositionLimit(wmm_robot), JointSpeedLimit(wmm_robot)]
        if with_limit:
            limit = mink.CollisionAvoidanceLimit(model, [([pair[0]], [pair[1]])], gain=DT_S / 2,
                                                 minimum_distance_from_collisions=0.02,
                                                 collision_detection_distance=0.1)  # fmt: skip
            constraints.append(MinkLimit(wmm_robot, limit))
        ctrl = make("hqp", stack=Stack([[MinkTask(wmm_robot, hand, dt_s=DT_S)]], constraints))
        q, d_min = wmm_robot.q0.copy(), np.inf
        for _ in range(300):
            q = q + ctrl.step(q, np.zeros(6), np.zeros(3)).dq * DT_S
            d_min = min(d_min, _distance(model, q, *pair))
        return d_min

    assert closest(False) < -0.05  # through the chassis
    assert closest(True) > 0.0


def test_a_mink_limit_gives_the_command_of_mink_solve_ik_where_it_is_active(wmm_robot, model):
    """Velocity limits of mink bound a step by v_max dt: on dq that is v_max itself."""
    q = wmm_robot.q0.copy()
    hand = _hand(model, q, [0.05, 0.0, -0.05], position_cost=1.0, orientation_cost=1.0)
    posture = mink.PostureTask(model, cost=1e-2)
    posture.set_target(q)
    speeds = {n: 0.2 for n in wmm_robot.joint_names[3:]}
    limits = [mink.VelocityLimit(model, speeds), mink.ConfigurationLimit(model)]
    ours = [MinkLimit(wmm_robot, lim, name=f"limit{i}") for i, lim in enumerate(limits)]
    stack = Stack([_level(wmm_robot, [hand, posture])], ours)
    ctrl = make("hqp", solver="daqp-hier", stack=stack)
    out = command_at(ctrl, q)
    theirs = mink.solve_ik(mink.Configuration(model, q), [hand, posture], DT_S, "daqp",
                           damping=ctrl.cfg.regularisation, limits=limits)  # fmt: skip
    assert np.max(np.abs(out.dq[3:])) == pytest.approx(0.2, abs=1e-9)  # a speed limit holds
    np.testing.assert_allclose(out.dq, theirs, rtol=0, atol=1e-8)


def test_a_mink_model_of_other_joints_is_refused_with_the_joints_it_needs(wmm_robot):
    other = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint name='j' type='hinge'/><geom size='0.1'/></body>"
        "</worldbody></mujoco>"
    )
    with pytest.raises(WmmError, match="base_x, base_y, base_yaw, joint_1.*this one has j"):
        MinkLimit(wmm_robot, mink.ConfigurationLimit(other))
    with pytest.raises(WmmError, match="base_x, base_y, base_yaw, joint_1.*this one has j"):
        MinkTask(wmm_robot, mink.PostureTask(other, cost=1.0), dt_s=DT_S, model=other)
    with pytest.raises(TypeError, match="not a mink task"):
        MinkTask(wmm_robot, JointSpeedLimit(wmm_robot), dt_s=DT_S)


def test_the_example_task_names_mink_elements_and_runs_closed_loop(wmm_robot):
    from wmm_qp.runtime import run_task
    from wmm_qp.task import load_task

    task = load_task(EXAMPLE / "mink_cane.toml").with_overrides(duration_s=4.0)
    types = [e.type for level in task.stack.levels for e in level]
    assert types == ["ee_velocity", "mink.PostureTask"]
    assert "mink.CollisionAvoidanceLimit" in [e.type for e in task.stack.constraints]
    res = run_task(task)
    m = res.metrics
    assert m["nan_commands"] == 0 and m["fallback_ticks"] == 0
    assert m["primary_task_stuck_ticks"] == 0
    arm = res.log["q"][:, 3:] - wmm_robot.params.configuration("q_feae")[3:]
    assert np.linalg.norm(arm[-1]) < 0.5 * np.linalg.norm(arm[0])  # toward q_feae


def _stack_file(tmp_path, block: str) -> str:
    text = (EXAMPLE / "mink_cane.toml").read_text()
    head = text[: text.index("[stack.posture]")]
    tail = text[text.index("[stack.self_clear]") :]
    path = tmp_path / "t.toml"
    path.write_text(head + "[stack.posture]\n" + block + "\n" + tail)
    return path


@pytest.mark.parametrize(
    ("block", "message"),
    [
        ('type = "mink.PostureTsk"\ncost = 1.0',
         r"stack\.posture\.type: unknown objective type 'mink\.PostureTsk'; valid choices: "
         r"ee_velocity, .*mink\.AxisAlignTask, .*mink\.FrameTask, .*mink\.PostureTask"),
        ('type = "mink.PostureTask"\ncosts = 1.0',
         r"stack\.posture\.costs: unknown key; valid keys: cost, gain, lm_damping, "
         r"target_configuration, type, weight"),
        ('type = "mink.PostureTask"\ngain = 0.1', r"stack\.posture\.cost: required"),
        ('type = "mink.FrameTask"\nframe_name = "end_effector"\nframe_type = "joint"\n'
         "position_cost = 1.0\norientation_cost = 1.0",
         r"stack\.posture\.frame_type: must be one of body, geom, site"),
        ('type = "mink.FrameTask"\nframe_name = "end_effector"\nframe_type = "body"\n'
         "position_cost = 1.0\norientation_cost = 1.0\ntarget_quaternion_wxyz = [1, 1, 0, 0]",
         r"stack\.posture\.target_quaternion_wxyz: must be a unit quaternion"),
        ('type = "mink.DofFreezingTask"',
         r"stack\.posture: mink\.DofFreezingTask: its argument dof_indices .* cannot be given"),
    ],
)  # fmt: skip
def test_a_bad_mink_element_in_a_task_file_is_a_one_line_error(tmp_path, block, message):
    from wmm_qp.runtime.task_check import check_task
    from wmm_qp.task import load_task

    with pytest.raises(TaskFileError, match=message) as info:  # as a run checks it
        check_task(load_task(_stack_file(tmp_path, block)))
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("block", "message"),
    [
        ('type = "mink.FrameTask"\nframe_name = "gripper"\nframe_type = "body"\n'
         "position_cost = 1.0\norientation_cost = 1.0",
         r"'posture' \(mink\.FrameTask\): body 'gripper' does not exist.*'end_effector'"),
        ('type = "mink.PostureTask"\ncost = 1.0\ntarget_configuration = "home"',
         r"'posture' \(mink\.PostureTask\): target_configuration: 'home' .* valid: q0, q_feae"),
        ('type = "mink.FrameTask"\nframe_name = "end_effector"\nframe_type = "body"\n'
         "position_cost = [1.0, 1.0]\norientation_cost = 1.0",
         r"'posture' \(mink\.FrameTask\): .*position"),
    ],
)  # fmt: skip
def test_what_only_the_model_can_refuse_is_refused_when_the_stack_is_built(
    tmp_path, block, message
):
    from wmm_qp.task import load_task

    task = load_task(_stack_file(tmp_path, block))
    with pytest.raises(WmmError, match=message) as info:
        make("hqp", stack=task.stack)
    assert "\n" not in str(info.value)


def test_a_frame_task_from_a_task_file_targets_the_pose_it_gives(tmp_path, model):
    from wmm_qp.task import load_task

    block = ('type = "mink.FrameTask"\nframe_name = "end_effector"\nframe_type = "body"\n'
             "position_cost = [1.0, 1.0, 1.0]\norientation_cost = 0.5\n"
             "target_position_world_m = [0.6, 0.1, 0.3]")  # fmt: skip
    task = load_task(_stack_file(tmp_path, block))
    ctrl = make("hqp", stack=task.stack)
    objective = ctrl.stack.levels[1][0]
    target = objective.task.transform_target_to_world
    np.testing.assert_allclose(target.translation(), [0.6, 0.1, 0.3])
    q0 = mink.Configuration(model, ctrl.robot.q0)
    pose = q0.get_transform_frame_to_world("end_effector", "body")  # the orientation at q0
    np.testing.assert_allclose(target.rotation().wxyz, pose.rotation().wxyz, atol=1e-12)


@pytest.mark.parametrize(
    ("block", "message"),
    [
        ('type = "mink.PostureTask"\ncost = [1.0, 1.0, 1.0]',
         r"'posture' \(mink\.PostureTask\): .*\(3,\)"),
        ('type = "mink.FrameTask"\nframe_name = "no_such_body"\nframe_type = "body"\n'
         "position_cost = 1.0\norientation_cost = 1.0",
         r"'posture' \(mink\.FrameTask\): .*no_such_body"),
    ],
)  # fmt: skip
def test_run_check_refuses_what_only_the_model_can_tell_in_one_line(tmp_path, capsys, block,
                                                                    message):  # fmt: skip
    from wmm_qp.apps.cli import main

    assert main(["run", str(_stack_file(tmp_path, block)), "--check"]) == 2
    err = capsys.readouterr().err.strip()
    assert re.search(message, err) and "\n" not in err, err
    assert not list(tmp_path.glob("*.rrd"))


def test_a_stack_built_in_python_runs_closed_loop_and_is_recorded_by_its_names(
    wmm_robot, model, tmp_path
):
    """The admittance's end-effector twist over mink's PostureTask, mink's self-collision
    limit and our bounds, built in Python and run on the simulated robot like a task file's."""
    from wmm_qp.control.constraints import JointPositionLimit, JointSpeedLimit, WheelSpeedLimit
    from wmm_qp.control.objectives import EndEffectorVelocity
    from wmm_qp.records.reader import read_recording_contents
    from wmm_qp.runtime.run import run_task
    from wmm_qp.task import load_task

    task = load_task(EXAMPLE / "mink_cane.toml").with_overrides(duration_s=4.0)
    posture = mink.PostureTask(model, cost=[0.0] * 3 + [1.0] * 7, gain=0.005)
    posture.set_target(wmm_robot.params.configuration("q_feae"))
    pairs = [([a], [b]) for a, b in wmm_robot.params.self_pairs]
    clear = mink.CollisionAvoidanceLimit(model, pairs, minimum_distance_from_collisions=0.02)
    stack = Stack(
        [[EndEffectorVelocity(wmm_robot)], [MinkTask(wmm_robot, posture, dt_s=task.control_dt_s)]],
        [JointPositionLimit(wmm_robot), JointSpeedLimit(wmm_robot), WheelSpeedLimit(wmm_robot),
         MinkLimit(wmm_robot, clear)],
    )  # fmt: skip
    result = run_task(task.with_overrides(stack=stack), rrd_path=tmp_path / "python_stack.rrd")
    m, log = result.metrics, result.log
    assert m["nan_commands"] == 0 and m["fallback_ticks"] == 0
    arm = log["q"][:, 3:] - wmm_robot.params.configuration("q_feae")[3:]
    assert np.linalg.norm(arm[-1]) < 0.8 * np.linalg.norm(arm[0])  # toward q_feae
    stack_meta = read_recording_contents(result.rrd_path).runlog.meta["stack"]
    names = [[e["name"] for e in lv] for lv in stack_meta["levels"]]
    assert names == [["EndEffectorVelocity"], ["PostureTask"]]
    assert stack_meta["constraints"][-1]["type"] == "MinkLimit"
