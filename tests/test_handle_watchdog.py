"""The handle watchdog: it holds a handle that sinks below the admittance's prediction,
lets go when the user does, and never trips on a lean the admittance explains."""

import numpy as np
import pytest

from wmm_qp.control.admittance import AdmittanceConfig
from wmm_qp.runtime import run_task
from wmm_qp.runtime.handle_watchdog import HandleWatchdog, WatchdogConfig
from wmm_qp.sim.forces import ForceSchedule, ForceSegment
from wmm_qp.task import load_task

DT = 0.01


def test_the_prediction_is_the_admittance_sink_and_only_a_sink_below_it_trips():
    cfg, adm = WatchdogConfig(), AdmittanceConfig()
    dog = HandleWatchdog(cfg, adm, DT)
    lean = np.array([0.0, 0.0, -45.0])
    for _ in range(1000):
        dog.advance(lean)
    z0 = 0.5
    steady = z0 - 45.0 / adm.K_d[2]  # F_z / K_d below the start, 3 cm
    assert dog.check(steady, z0, lean) is False and dog.sink_m == pytest.approx(0.0, abs=1e-6)
    dog.check(steady + 0.1, z0, lean)  # a handle held higher: nobody falls
    assert not dog.held
    dog.check(steady - 0.9 * cfg.sink_tolerance_m, z0, lean)
    assert not dog.held
    dog.check(steady - 1.1 * cfg.sink_tolerance_m, z0, lean)
    assert dog.held and dog.trips == 1
    # held while the user leans; free once the deadband's output stays below release_n
    released = [dog.check(steady, z0, np.array([0.0, 0.0, -2.0])) for _ in range(101)]
    assert released.index(True) == int(round(cfg.release_s / DT)) - 1 and not dog.held


def _weak_joint_task():
    """From the FEAE configuration, a 30 N lean (10 N forward) from 1.2 s; joint 4's servo
    gives only 0.4 of its 40 Nm from 2 s (the lean needs about 33 Nm there); the user lets
    go at 3.8 s and pushes 15 N forward from 5.4 s."""
    task = load_task("tasks/stumble.toml")
    lean = ForceSegment(1.2, 3.8, (10.0, 0.0, -30.0), ramp_s=0.5)
    push = ForceSegment(5.4, 7.5, (15.0, 0.0, 0.0), ramp_s=0.5)
    return task.with_overrides(
        forces=ForceSchedule([lean, push]),
        duration_s=7.5,
        faults={"weak_joint_s": [2.0, 7.5], "weak_joint": 4, "weak_torque_fraction": 0.4},
    )


def test_a_handle_that_sinks_is_held_and_letting_go_frees_the_robot():
    task = _weak_joint_task()
    result = run_task(task)
    log, m = result.log, result.metrics
    t, z = log["t_s"], log["x_ee_m"][:, 2]
    held = log["handle_watchdog"] > 0.5
    sink = log["handle_sink_m"]
    tol = task.watchdog.sink_tolerance_m
    assert m["watchdog_holds"] == 1
    trip = int(np.argmax(held))
    assert sink[trip] > tol and sink[trip - 1] <= tol  # tripped where it crossed
    assert np.all(log["status"][held] == 6)  # watchdog_hold
    # held stiff while the user still leans (after the overshoot of the trip, until the
    # lean eases at 3.3 s): the handle moves less than 5 mm
    leaning = held & (t > t[trip] + 0.2) & (t < 3.3)
    assert leaning.sum() > 50 and np.ptp(z[leaning]) < 0.005
    # let go (the lean falls within the deadband for good before 3.8 s): free once the
    # estimate has stayed within it for release_s, not before
    quiet = np.abs(log["f_true_world_n"]).max(axis=1) < task.observer.deadband_n
    let_go = t[np.flatnonzero(~quiet & (t < 5.0))[-1] + 1]
    release = trip + int(np.argmin(held[trip:]))
    assert 0.0 <= t[release] - let_go - task.watchdog.release_s <= 0.3
    assert not held[release:].any() and m["held_at_end"] is None
    # taken up where the handle is: no jump, and the push then leads the handle
    assert np.max(np.abs(np.diff(z[release - 5 : release + 20]))) < 0.002
    x = log["x_ee_m"][:, 0]
    assert x[-1] - x[np.searchsorted(t, 5.4)] > 0.05


def test_pinv_is_measured_not_held_and_a_run_that_ends_held_says_why():
    # the paper's eq. 2 from q0 under 30 N: joints saturate and run into their stops,
    # whose torque the estimate reads as a force; the estimate check holds to the end
    task = load_task("tasks/payload_30n_from_q0.toml")
    task = task.with_overrides(controller={"kind": "pinv"}, duration_s=19.0)
    m = run_task(task)
    assert m.metrics["watchdog_holds"] is None
    assert np.nanmax(m.log["handle_sink_m"]) > 0.2  # it fell: measured all the same
    reason = m.metrics["held_at_end"]
    assert reason.startswith("held by the estimate check") and "past the range" in reason


def _moving_controller(handle_down_m_s: float, seed: int):
    """The fall-risk family's controller at q_feae after a command that lowers the handle
    at ``handle_down_m_s`` while the arm moves at about 1 rad/s in the end effector's
    null space (the arm reconfiguring under a load it cannot yet carry)."""
    from wmm_qp.robot import RobotModel
    from wmm_qp.runtime.build import build_parts

    task = load_task("tasks/campaign_fall_risk.toml")
    robot = RobotModel(task.robot_file)
    ctrl = build_parts(task, robot).controller
    q = np.asarray(task.q0, dtype=float)
    J = robot.jacobian(q)
    null = np.linalg.svd(J)[2][6:].T  # 10 x 4
    dq_null = null @ np.random.default_rng(seed).normal(size=4)
    dq_null *= 1.0 / np.abs(dq_null[3:]).max()
    dq_down = np.linalg.pinv(J) @ np.array([0.0, 0.0, -handle_down_m_s, 0.0, 0.0, 0.0])
    ctrl.dq_prev = dq_null + dq_down
    ctrl.wheel_speed_prev_rad_s = None
    return ctrl, robot, q, J


@pytest.mark.parametrize(("down", "seed"), [(0.3, 0), (0.3, 1), (0.2, 2), (0.4, 3)])
def test_each_tick_of_the_hold_moves_the_handle_less_than_a_brake_along_the_last_command(
    down, seed
):
    # 60 held ticks, the joints moved by their command (the servo followed); at each, the
    # brake from the same state for comparison. The vertical counts 10 times in the
    # handle's level (the end effector objective's vertical_weight).
    from wmm_qp.runtime.handle_hold import HandleHold

    ctrl, robot, q, _ = _moving_controller(down, seed)
    hold = HandleHold(ctrl, DT)
    hold.start(ctrl)
    inner, f, w = hold.controller, np.array([0.0, 0.0, -60.0]), np.array([1, 1, 10, 1, 1, 1])
    speeds = [np.abs(inner.dq_prev[3:]).max()]
    for _ in range(60):
        J = robot.jacobian(q)
        before = (inner.dq_prev.copy(), inner.wheel_speed_prev_rad_s)
        braked = inner.brake(q, f)
        inner.dq_prev, inner.wheel_speed_prev_rad_s = before
        held = hold.command(q, f)
        assert held.bound_excess <= 1e-6  # inside every bound (acceleration, torque, ...)
        assert np.linalg.norm(w * (J @ held.dq)) <= np.linalg.norm(w * (J @ braked.dq)) + 1e-6
        speeds.append(np.abs(held.dq[3:]).max())
        q = q + DT * held.dq
    assert np.all(np.diff(speeds) <= 1e-3)  # the fastest joint never sped up
    assert speeds[-1] < 0.5 * speeds[0]


@pytest.mark.parametrize("index", [467, 269])
def test_a_watchdog_hold_in_a_heavy_stumble_stops_the_sink_and_brings_the_arm_to_rest(index):
    # fall-risk scenarios (seed 0) whose stumble (about 100 N) the arm, rated for 80 N,
    # cannot carry as it comes: the handle gives way and the watchdog trips while the arm
    # reconfigures at up to 1.4 rad/s. Braked along the last command the handle sank on
    # 5-9 cm after the trip.
    from wmm_qp.apps.campaign import CampaignSpec, base_and_robot, make_scenario

    spec = CampaignSpec(runs=500, seed=0, family="fall_risk")
    base, robot = base_and_robot("tasks/campaign_fall_risk.toml")
    task, _ = make_scenario(spec, index, base, robot)
    task = task.with_overrides(stack={"torque_headroom": {"rated_load_n": 80.0}})
    log = run_task(task, robot=robot).log
    held = log["handle_watchdog"] > 0.5
    assert held.any()
    trip = int(np.argmax(held))
    end = trip + int(np.argmin(held[trip:])) if not held[trip:].all() else log.n
    z = log["x_ee_m"][trip:end, 2]
    assert z[0] - z.min() < 0.03
    assert np.abs(log["dq"][end - 50 : end, 3:]).max() < 0.03  # at rest, held stiff


@pytest.mark.parametrize("index", [245, 353])
def test_after_a_stumble_held_by_both_the_watchdog_and_the_support_mode_let_go_frees_both(
    index,
):
    # fall-risk runs (seed 0): a 71-78 N stumble from q0 on the 110 N cane trips the
    # watchdog with the support mode on; the user lets go at 8.5 s. The support mode's
    # release (below 20 N for 1 s) counts down during the hold too: it had waited for the
    # watchdog's release, and both runs ended held.
    from wmm_qp.apps.campaign import CampaignSpec, base_and_robot, make_scenario

    base, robot = base_and_robot("tasks/campaign_fall_risk.toml")
    task, _ = make_scenario(CampaignSpec(runs=500, seed=0, family="fall_risk"), index, base, robot)
    result = run_task(task, robot=robot)
    log = result.log
    held, support = log["handle_watchdog"] > 0.5, log["support_mode"] > 0.5
    assert held.any() and (held & support).any()
    released = np.flatnonzero(held)[-1] + 1
    assert released < log.n and not held[released:].any()
    assert not support[released:].any()
    assert result.metrics["held_at_end"] is None
