"""FEAE's objectives own what FEAE keeps between ticks: its measure H, its schedule (the
held gradient, the idle state), its weights; a stack built in Python climbs H with no
controller wiring, objectives sharing a schedule evaluate and advance it once a tick."""

from __future__ import annotations

import textwrap

import numpy as np

from wmm_qp.control.constraints import JointPositionLimit, JointSpeedLimit
from wmm_qp.control.feae import FeaeConfig
from wmm_qp.control.objectives import EndEffectorVelocity, FeaeClimb, FeaeVelocity
from wmm_qp.control.stack import Stack
from wmm_qp.task import load_task
from wmm_qp.testing import make


def _hold_handle(ctrl, robot, q, ticks):
    """``ticks`` ticks of holding the handle where it is (no force): (q, H per tick)."""
    ee = EndEffectorVelocity(robot)
    ee.set_target(*robot.fk(q))
    hs = []
    for _ in range(ticks):
        out = ctrl.step(q, ee.twist_at(*robot.fk(q)), np.zeros(3))
        q = q + out.dq * ctrl.dt_s
        hs.append(out.feae_h)
    return q, np.array(hs)


def _python_stack(robot, feae: FeaeConfig | None) -> Stack:
    return Stack(
        levels=[[EndEffectorVelocity(robot)], [FeaeVelocity(robot, feae=feae)]],
        constraints=[JointPositionLimit(robot), JointSpeedLimit(robot)],
    )


def test_a_feae_objective_built_in_python_climbs_h_with_a_schedule_of_its_own(robot):
    q0 = robot.q0.copy()
    on = make("hqp", robot=robot, solver="proxsuite", stack=_python_stack(robot, None))
    off_cfg = FeaeConfig(enabled=False)
    off = make("hqp", robot=robot, solver="proxsuite", stack=_python_stack(robot, off_cfg))
    q_on, h_on = _hold_handle(on, robot, q0, 100)
    q_off, h_off = _hold_handle(off, robot, q0, 100)
    # the paper's Table 1 by default: the arm reconfigures and H rises, the handle held
    assert h_on[-1] > 1.02 * h_on[0] and np.ptp(h_off) < 1e-9
    assert np.linalg.norm(robot.fk(q_on)[0] - robot.fk(q0)[0]) < 2e-3
    # FEAE off: the least-norm level keeps the arm where it is
    assert np.abs(q_off - q0).max() < 1e-6
    assert on.feae is on.stack.levels[1][0].schedule


def _both_feae_objectives(tmp_path, extra: str = ""):
    path = tmp_path / "t.toml"
    path.write_text(textwrap.dedent(f"""\
        duration_s = 0.5
        [stack]
        levels = [["ee_velocity"], ["feae_climb"], ["feae"]]
        [feae]
        {extra}
        """))  # fmt: skip
    return load_task(path)


def test_feae_and_feae_climb_in_one_stack_share_one_schedule_evaluated_once_a_tick(tmp_path, robot):
    task = _both_feae_objectives(tmp_path, "converged_rate_per_s = 1e-9")
    ctrl = make("hqp", robot=robot, solver="daqp-hier", stack=task.stack, feae=task.feae)
    climb, velocity = ctrl.stack.levels[1][0], ctrl.stack.levels[2][0]
    assert isinstance(climb, FeaeClimb) and isinstance(velocity, FeaeVelocity)
    assert climb.schedule is velocity.schedule is ctrl.feae
    calls = []
    evaluate = climb.feae.evaluate

    def counted(*args, **kwargs):
        calls.append(1)
        return evaluate(*args, **kwargs)

    climb.feae.evaluate = counted
    _hold_handle(ctrl, robot, robot.q0.copy(), 7)
    assert len(calls) == 7
    # each objective shows the schedule the command: it advances its test once a tick
    np.testing.assert_allclose(ctrl.feae._slow_s, 7 * ctrl.dt_s, rtol=1e-12)


def test_a_reset_makes_an_idle_feae_objective_climb_again(tmp_path, robot):
    # converged at once: any climb slower than 1e3 H per second for 0.05 s idles it
    task = _both_feae_objectives(tmp_path, "converged_rate_per_s = 1e3\nconverged_hold_s = 0.05")
    ctrl = make("hqp", robot=robot, solver="daqp-hier", stack=task.stack, feae=task.feae)
    q = robot.q0.copy()
    _hold_handle(ctrl, robot, q, 10)
    assert ctrl.feae.idle
    climb = ctrl.stack.levels[1][0]
    assert not climb.dq_n(ctrl.configuration_at(q, np.zeros(6), np.zeros(3))).any()
    ctrl.reset()
    assert not ctrl.feae.idle
    assert np.linalg.norm(climb.dq_n(ctrl.configuration_at(q, np.zeros(6), np.zeros(3)))) > 0
