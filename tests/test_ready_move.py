"""A blind start (the straight arm feels neither a sideways push nor a payload): the arm
bends out along a planned path before anyone is followed, the handle only going down,
then follows a push as from any other start; elsewhere nothing changes."""

from __future__ import annotations

import numpy as np
import pytest

from wmm_qp.paths import TASKS_DIR
from wmm_qp.records.metrics import handle_drop_m
from wmm_qp.records.runlog import RunLog
from wmm_qp.runtime.pipeline import Pipeline
from wmm_qp.runtime.ready_move import ReadyMove, ReadyPhase, sensing_measure
from wmm_qp.runtime.run import run_meta
from wmm_qp.runtime.simulation import Simulation
from wmm_qp.sim.forces import ForceSchedule, ForceSegment
from wmm_qp.task import load_task
from wmm_qp.testing import make

PUSH_N = 10.9  # sideways, from 3 s


def _m(robot, q) -> float:
    return sensing_measure(robot.jacobian(np.asarray(q, float))[:3, robot.n_base :])


def test_the_sensing_measure_is_at_most_the_smallest_singular_value_and_zero_only_if_singular():
    rng = np.random.default_rng(4)
    for _ in range(200):
        J = rng.normal(size=(3, 7))
        s = np.linalg.svd(J, compute_uv=False)
        assert s[-1] / np.sqrt(3.0) <= sensing_measure(J) <= s[-1] * (1 + 1e-12)
    U, _, Vt = np.linalg.svd(rng.normal(size=(3, 7)), full_matrices=False)
    assert sensing_measure(U @ np.diag([1.0, 0.5, 0.0]) @ Vt) < 1e-12  # rank 2


def test_the_planned_path_keeps_the_handle_in_the_plane_and_its_orientation(robot):
    for q_arm in ([0.0] * 7, [0.7, 0.0, 0.0, 0.0, 0.0, 0.0, -0.5], [0.3, 0.1, 0, 0.15, 0, 0.1, 0]):
        q0 = np.zeros(robot.nq)
        q0[robot.n_base :] = q_arm
        move = ReadyMove.plan(robot, q0)
        q1 = q0.copy()
        q1[robot.n_base :] = move.path[-1]
        (x0, R0), (x1, R1) = robot.fk(q0), robot.fk(q1)
        assert _m(robot, q0) < 0.05 and _m(robot, q1) >= 0.13
        assert np.abs(x1[:2] - x0[:2]).max() < 2e-3 and x1[2] < x0[2]
        assert np.linalg.norm(R1 - R0) < 1e-2
        assert 1.0 < move.duration_s < 3.0  # the joints within 0.7 rad/s and 2 rad/s^2
    # not blind (q0, q_feae), or blind but loaded (the torque headroom moves it): no phase
    ctrl = make("hqp", robot=robot)
    q_forward = np.zeros(robot.nq)
    q_forward[4] = 1.05
    assert ReadyMove.plan(robot, robot.q0) is None
    assert ReadyMove.plan(robot, robot.params.configuration("q_feae")) is None
    assert ReadyPhase.for_run(ctrl, q_forward, ctrl.dt_s) is None


def _run_from(robot, q0: list[float], duration_s: float = 7.0) -> RunLog:
    push = ForceSegment(3.0, duration_s + 1.0, (0.0, PUSH_N, 0.0), ramp_s=0.5, kind="user")
    task = load_task(TASKS_DIR / "admittance_feae.toml").with_overrides(
        duration_s=duration_s, q0=q0, forces=ForceSchedule([push])
    )
    sim = Simulation(Pipeline(task, robot))
    meta = run_meta(task, robot, task.observer.kind)
    meta["ready_move_s"] = sim.pipe.ready.move.duration_s
    log = RunLog(capacity=task.n_ticks, meta=meta)
    for i in range(task.n_ticks):
        sim.tick(i, log)
    sim.complete(log)
    return log


@pytest.mark.parametrize(
    ("q0", "rel"),
    [([0.0] * 10, 0.05),  # straight up
     ([0.5, -0.3, 0.7] + [0.0] * 7, 0.05),  # from another base pose
     ([0.0] * 3 + [0.7, 0, 0, 0, 0, 0, -0.5], 0.05),  # straight, joints 1 and 7 turned
     ([0.0] * 4 + [0.25] + [0.0] * 5, 0.12)],  # tilted a little (m 0.157 after: the
)  # estimate reads the push 7% high there)  # fmt: skip
def test_from_a_straight_arm_the_cane_bends_out_then_follows_a_sideways_push(robot, q0, rel):
    log = _run_from(robot, q0)
    t = log["t_s"]
    m = np.array([_m(robot, q) for q in log["q_meas"]])
    assert m[0] < 0.05
    # the observer's force map undamped (sigma_min >= 0.1 m) within 2 s, and so after
    assert m[int(np.searchsorted(t, 2.0)) :].min() >= 0.1
    assert not np.nan_to_num(log["saturated"]).any()
    assert not np.nan_to_num(log["handle_watchdog"]).any()
    assert not np.isin(log["status"], [1, 4]).any()  # never held back, never a fallback
    # the bend only lowers the handle: it stays within 1 cm in the plane
    before_push = t < 3.0
    assert np.abs(log["x_ee_m"][before_push, :2] - log["x_ee_m"][0, :2]).max() < 0.01
    assert handle_drop_m(log) < 0.005  # no sink below the prediction once it is done
    late = (t >= 5.0) & (t <= 6.9)
    v_y = np.polyfit(t[late], log["x_ee_m"][late, 1], 1)[0]
    assert v_y == pytest.approx(PUSH_N / 200.0, rel=rel)


def test_a_blind_start_is_said_in_one_line(capsys):
    from wmm_qp.apps import cli

    task = str(TASKS_DIR / "admittance_feae.toml")
    rc = cli.main(["run", task, "--set", "q0=[0,0,0,0,0,0,0,0,0,0]", "--duration", "0.5",
                   "--no-rrd", "--quiet", "--json"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 0
    (line,) = [s for s in err.splitlines() if s.startswith("start: ")]
    assert "bends out first" in line and " s, the handle goes down" in line
    cli.main(["run", task, "--duration", "0.2", "--no-rrd", "--quiet", "--json"])
    assert "start: " not in capsys.readouterr().err  # q_feae: nothing to say
