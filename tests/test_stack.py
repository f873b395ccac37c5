"""The stack as data: declared in a task file or built in Python, any number of strict
levels, elements registered by name, and the three-level example task."""

from __future__ import annotations

import dataclasses
import textwrap

import numpy as np
import pytest

from wmm_qp.control.objectives import EndEffectorVelocity, JointCentring
from wmm_qp.control.qp import make_backend
from wmm_qp.control.registry import lookup, register_constraint, register_objective, unregister
from wmm_qp.control.solve import solve_stack
from wmm_qp.control.stack import Constraint, Inequalities, Names, Objective, Stack
from wmm_qp.control.stack_spec import default_stack, parse_stack
from wmm_qp.errors import TaskFileError, UnknownChoiceError
from wmm_qp.options import option
from wmm_qp.paths import TASKS_DIR
from wmm_qp.records.runlog import RunLog
from wmm_qp.runtime.pipeline import Pipeline
from wmm_qp.runtime.simulation import Simulation
from wmm_qp.runtime.task_check import check_task
from wmm_qp.task import load_task
from wmm_qp.testing import command_at, make

THREE = TASKS_DIR / "three_level_stack.toml"


def _write(tmp_path, body: str):
    path = tmp_path / "t.toml"
    path.write_text(textwrap.dedent(body))
    return path


def test_the_default_stack_is_the_kinds_and_its_blocks_set_take_out_or_weigh_its_elements():
    from wmm_qp.control.stack_spec import HEADROOM_DAMPING

    spec = default_stack("hqp")
    assert [[e.name for e in lv] for lv in spec.levels] == [
        ["ee_velocity"],
        ["torque_headroom", "feae"],
    ]
    assert spec.levels[1][1].weight == HEADROOM_DAMPING
    assert [c.name for c in spec.constraints] == [
        "joint_position",
        "joint_speed",
        "wheel_speed",
        "torque",
        "load_envelope",
        "acceleration_torque",
        "joint_acceleration",
        "wheel_acceleration",
        "collision",
    ]
    blocks = parse_stack({"collision": {"enabled": False}, "torque": {"margin": 0.9},
                          "feae": {"weight": 2.0}}, "<test>").blocks  # fmt: skip
    given = default_stack("hqp", blocks)
    assert "collision" not in [c.name for c in given.constraints]
    torque = next(c for c in given.constraints if c.name == "torque")
    assert torque.params == {"load_rate": True, "margin": 0.9}
    assert given.levels[1][1].weight == 2.0
    wqp = default_stack("wqp")
    assert len(wqp.levels) == 1 and wqp.levels[0][0].weight is None  # its type's, 1e4


def test_a_declared_stack_equal_to_the_default_gives_the_same_commands(robot):
    table = {
        "levels": [["ee_velocity"], ["torque_headroom", "feae"]],
        "constraints": [c.name for c in default_stack(make().cfg).constraints],
        "feae": {"weight": 3.0},
        "torque": {"load_rate": True},  # the default stack's: the headroom estimates it
    }
    default = make("hqp", robot=robot, solver="daqp-hier")  # bit-reproducible
    declared = make("hqp", robot=robot, solver="daqp-hier", stack=table)
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = robot.q0 + rng.normal(0, 0.1, robot.nq)
        dx_r, f = rng.normal(0, 0.02, 6), np.array([0.0, 0.0, -rng.uniform(0, 30)])
        a, b = command_at(default, q, dx_r, f), command_at(declared, q, dx_r, f)
        np.testing.assert_array_equal(a.dq, b.dq)
        assert a.status == b.status


def test_the_three_level_task_keeps_the_first_two_levels_and_centres_the_joints(robot):
    task = load_task(THREE).with_overrides(duration_s=6.0)
    pipe = Pipeline(task, robot)
    sim = Simulation(pipe)
    three = pipe.controller
    # the same objects without the third level, solved at the very same configurations
    two = Stack(three.stack.levels[:2], three.stack.constraints)
    backend = make_backend("daqp-hier")
    centring = next(o for o in three.stack.levels[2])
    log = RunLog(capacity=task.n_ticks)
    compared = improved = 0
    for i in range(task.n_ticks):
        sim.tick(i, log)
        state = three.configuration
        d3 = three.decide(state)
        d2 = solve_stack(state, two, three.dt_s, backend, three.cfg)
        if "fallback" in (d3.status, d2.status):
            continue
        levels, _ = three.stack.level_rows(state)
        for lv in levels[:2]:  # the levels above keep their optimum, to the solver's 1e-6
            r3 = np.linalg.norm(lv.A @ d3.dq - lv.b)
            r2 = np.linalg.norm(lv.A @ d2.dq - lv.b)
            assert abs(r3 - r2) <= 1e-6 * (1.0 + r2), (i, lv.name, r3, r2)
        A3, b3 = centring.rows(state)
        e3, e2 = np.linalg.norm(A3 @ d3.dq - b3), np.linalg.norm(A3 @ d2.dq - b3)
        assert e3 <= e2 + 1e-9  # the third level only ever helps its own objective
        improved += e3 < e2 - 1e-6
        compared += 1
    assert compared > 0.95 * task.n_ticks
    assert improved > 0.5 * compared  # where the null space allows it, it does
    q = log["q"]
    start, end = centring.distance(q[0]), centring.distance(q[-1])
    without = Simulation(
        Pipeline(
            task.with_overrides(
                stack={"levels": [["ee_velocity"], ["feae_climb"]],
                       "constraints": ["joint_position"]}
            ),
            robot,
        )
    )  # fmt: skip
    log2 = RunLog(capacity=task.n_ticks)
    for i in range(task.n_ticks):
        without.tick(i, log2)
    # the joints come towards mid-range (FEAE's climb pulls them too: level 2 wins), which
    # they do not without level 3
    assert end < 0.95 * start
    assert end < 0.9 * centring.distance(log2["q"][-1])


class _Heading(Objective):
    """A test objective: the base's yaw rate toward zero."""

    @dataclasses.dataclass(frozen=True)
    class Options:
        gain: float = option(1.0, "yaw rate per rad of heading", unit="1/s", positive=True)

    def __init__(self, robot, options=None, weight=None) -> None:
        super().__init__(weight)
        self.gain = (options or self.Options()).gain

    def rows(self, state):
        A = np.zeros((1, state.q.size))
        A[0, 2] = 1.0
        return A, np.array([-self.gain * state.q[2]])


class _Slow(Constraint):
    """A test constraint: the base no faster than 1 cm/s along x."""

    def __init__(self, robot) -> None:
        super().__init__()
        self._ub = np.full(robot.nq, np.inf)
        self._ub[0] = 0.01
        self._names = tuple(f"{n}_slow" for n in robot.joint_names)

    def compute(self, state, dt, out=None):
        return Inequalities(lb=-self._ub, ub=self._ub)

    def names(self):
        return Names(box=self._names)


def test_a_registered_objective_and_constraint_are_named_from_a_task_file(tmp_path, robot):
    register_objective("test_heading", _Heading)
    register_constraint("test_slow", _Slow)
    try:
        path = _write(tmp_path, """
            duration_s = 0.5
            [controller]
            solver = "daqp-hier"
            [stack]
            levels = [["ee_velocity"], ["feae"], ["yaw"]]
            constraints = ["joint_position", "joint_speed", "slow"]
            [stack.yaw]
            type = "test_heading"
            gain = 2.0
            [stack.slow]
            type = "test_slow"
        """)  # fmt: skip
        task = load_task(path)
        ctrl = make("hqp", robot=robot, solver="daqp-hier", stack=task.stack)
        assert ctrl.stack.levels[2][0].gain == 2.0 and ctrl.stack.levels[2][0].name == "yaw"
        out = command_at(ctrl, robot.q0, np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0]))
        assert out.dq[0] <= 0.01 + 1e-9 and "base_x_slow_upper" in out.active_bounds
    finally:
        unregister("test_heading")
        unregister("test_slow")
    with pytest.raises(TaskFileError, match="test_heading.*valid choices: .*ee_velocity"):
        load_task(path)


def test_an_unknown_type_is_refused_with_every_available_one(tmp_path):
    with pytest.raises(UnknownChoiceError, match="joint_centring"):
        lookup("objective", "no_such")
    path = _write(tmp_path, """
        [stack]
        levels = [["ee_velocity"], ["nope"]]
    """)  # fmt: skip
    with pytest.raises(TaskFileError, match=r"stack\.nope: unknown objective type 'nope'; valid"):
        load_task(path)


@pytest.mark.parametrize(
    ("body", "key"),
    [
        ('levels = []', "stack.levels"),
        ('levels = [["ee_velocity"], []]', "stack.levels[1]"),
        ('levels = [["ee_velocity", "ee_velocity"]]', "stack.ee_velocity"),
        ('levels = [["ee_velocity"]]\n[stack.joint_centring]\ngain = 1.0', "stack.joint_centring"),
        ('levels = [["joint_centring"]]\n[stack.joint_centring]\ngain = -1.0',
         "stack.joint_centring.gain"),
        ('levels = [["joint_centring"]]\n[stack.joint_centring]\ngian = 1.0',
         "stack.joint_centring.gian"),
        ('levels = [["ee_velocity"]]\nconstraints = ["torque"]\n[stack.torque]\nweight = 2.0',
         "stack.torque.weight"),
        ('levels = [["ee_velocity"]]\n[stack.ee_velocity]\nweight = 0.0',
         "stack.ee_velocity.weight"),
    ],
)  # fmt: skip
def test_a_bad_stack_table_gets_a_one_line_error_naming_the_key(tmp_path, body, key):
    path = _write(tmp_path, "[stack]\n" + body + "\n")
    with pytest.raises(TaskFileError) as err:  # the options: where the run is built
        check_task(load_task(path))
    assert f": {key}:" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("old", "new"),
    [("torque_margin = 0.9", "[stack.torque] margin"),
     ("rated_load_n = 30.0", "[stack.torque_headroom] rated_load_n"),
     ("collision = false", "[stack.collision] enabled"),
     ("K_x = 5.0", "[stack.ee_velocity] K_x"),
     ("K_rot = 5.0", "[stack.ee_velocity] K_rot"),
     ("base_yaw_weight = 1e4", "[stack.feae] base_yaw_weight")],
)  # fmt: skip
def test_an_option_that_moved_to_the_stack_is_refused_with_its_new_name(tmp_path, old, new):
    path = _write(tmp_path, f"[controller]\n{old}\n")
    with pytest.raises(TaskFileError) as err:
        load_task(path)
    assert f"moved to the stack: set {new}" in str(err.value)
    assert "\n" not in str(err.value)


def test_wqp_refuses_a_stack_of_several_levels(robot):
    from wmm_qp.errors import WmmError

    with pytest.raises(WmmError, match="one weighted level"):
        make("wqp", robot=robot, stack={"levels": [["ee_velocity"], ["feae"]]})


def test_a_python_stack_with_joint_centring_centres_where_the_null_space_allows(robot):
    ctrl = make("hqp", robot=robot, solver="proxsuite",
                stack={"levels": [["ee_velocity"], ["joint_centring"]],
                       "constraints": ["joint_position", "joint_speed"]})  # fmt: skip
    ref = EndEffectorVelocity(robot)
    q = robot.q0.copy()
    x_d, R_d = robot.fk(q)
    ref.set_target(x_d, R_d)
    centring = JointCentring(robot)
    before = centring.distance(q)
    for _ in range(200):  # hold the end effector, the joints move toward mid-range
        out = ctrl.step(q, ref.twist_at(*robot.fk(q)), np.zeros(3))
        q = q + out.dq * 0.01
    assert centring.distance(q) < 0.8 * before
    assert np.linalg.norm(robot.fk(q)[0] - x_d) < 1e-3


def test_parse_stack_keeps_only_the_options_given():
    spec = parse_stack({"levels": [["ee_velocity"], ["c"]], "c": {"type": "joint_centring",
                        "gain": 2.0, "weight": 4.0}}, "<test>")  # fmt: skip
    e = spec.levels[1][0]
    assert (e.name, e.type, e.params, e.weight) == ("c", "joint_centring", {"gain": 2.0}, 4.0)
    assert spec.as_table()["levels"][1][0] == {"name": "c", "type": "joint_centring",
                                               "gain": 2.0, "weight": 4.0}  # fmt: skip


def test_solve_stack_at_the_controllers_configuration_gives_its_command(robot):
    ctrl = make("hqp", robot=robot, solver="daqp-hier")
    rng = np.random.default_rng(5)
    statuses = set()
    for _ in range(20):
        q = robot.params.configuration("q_feae") + rng.normal(0, 0.05, robot.nq)
        dx_r, f = rng.normal(0, 0.05, 6), np.array([0.0, 0.0, -rng.uniform(0, 40)])
        ctrl.reset()
        out = ctrl.step(q, dx_r, f)
        # the configuration the tick read, the stack with the target it was given
        sol = solve_stack(ctrl.configuration, ctrl.stack, ctrl.dt_s, make_backend("daqp-hier"))
        assert np.array_equal(sol.dq, out.dq) and sol.status == out.status
        assert len(sol.levels) == len(ctrl.stack.levels)
        if sol.status == "ok":
            assert set(sol.levels) <= {"solved", "empty"} and sol.levels[0] == "solved"
        statuses.add(out.status)
    assert "ok" in statuses


def _element_of(ctrl, name):
    every = [o for lv in ctrl.stack.levels for o in lv] + ctrl.stack.constraints
    return next((e for e in every if e.name == name), None)


@pytest.mark.parametrize(
    ("body", "name", "check"),
    [  # an option of the default stack's element, its weight, its removal
     ("[stack.torque]\nmargin = 0.9", "torque", lambda e: e.margin == 0.9),
     ("[stack.feae]\nweight = 2.0", "feae", lambda e: e.weight == 2.0),
     ("[stack.collision]\nenabled = false", "collision", lambda e: e is None),
     # an option of a declared stack's element, by its type's name
     ('[stack]\nlevels = [["ee_velocity"], ["centre"]]\n[stack.centre]\ntype = "joint_centring"'
      "\ngain = 2.0", "centre", lambda e: e.gain == 2.0)],
)  # fmt: skip
def test_an_elements_option_set_in_a_task_file_reaches_the_element(tmp_path, robot, body, name,
                                                                   check):  # fmt: skip
    task = load_task(_write(tmp_path, "duration_s = 0.5\n" + body + "\n"))
    ctrl = make("hqp", robot=robot, stack=task.stack)
    assert check(_element_of(ctrl, name))


def test_an_elements_options_from_python_are_checked_as_a_task_files_are(tmp_path, robot):
    from wmm_qp.control.constraints import TorqueLimit

    lim = TorqueLimit(robot, TorqueLimit.Options(margin=0.9))
    task = load_task(_write(tmp_path, "duration_s = 0.5\n[stack.torque]\nmargin = 0.9\n"))
    from_file = _element_of(make("hqp", robot=robot, stack=task.stack), "torque")
    assert np.array_equal(lim.tau_max_nm, from_file.tau_max_nm)
    with pytest.raises(ValueError, match="margin: must be <= 1.0"):
        TorqueLimit.Options(margin=1.5)
    with pytest.raises(TaskFileError, match=r"stack\.torque\.margin: must be <= 1\.0"):
        check_task(load_task(_write(tmp_path, "duration_s = 0.5\n[stack.torque]\nmargin = 1.5\n")))


def test_the_runs_eq3_takes_the_gains_of_the_stacks_end_effector_objective(tmp_path, robot):
    text = (TASKS_DIR / "feae_reconfiguration.toml").read_text()
    path = tmp_path / "t.toml"
    path.write_text(text.replace("K_x = 10.0", "K_x = 4.0").replace("K_rot = 10.0", "K_rot = 2.0"))
    pipe = Pipeline(load_task(path), robot)
    ee = pipe.controller.stack.levels[0][0]
    assert pipe.reference is ee and (ee.K_x, ee.K_rot) == (4.0, 2.0)
    x0, R0 = robot.fk(robot.q0)
    ee.set_target(x0 + np.array([0.0, 0.0, 0.01]), R0)
    np.testing.assert_allclose(ee.twist_at(x0, R0), [0, 0, 4.0 * 0.01, 0, 0, 0], atol=1e-12)


def test_a_stack_spec_made_in_python_with_levels_is_solved_as_given(robot):
    from wmm_qp.control.stack_spec import ElementSpec, StackSpec

    spec = StackSpec(
        ((ElementSpec("ee_velocity", "ee_velocity"),), (ElementSpec("feae", "feae"),)),
        (ElementSpec("joint_position", "joint_position"),),
    )
    ctrl = make("hqp", robot=robot, stack=spec)
    assert [[o.name for o in lv] for lv in ctrl.stack.levels] == [["ee_velocity"], ["feae"]]
    assert [c.name for c in ctrl.stack.constraints] == ["joint_position"]
    # levels left out: the default stack with the blocks
    blocks = parse_stack({"collision": {"enabled": False}}, "<test>")
    assert not blocks.declared
    names = [c.name for c in make("hqp", robot=robot, stack=blocks).stack.constraints]
    assert "torque" in names and "collision" not in names
