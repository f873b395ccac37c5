"""Faults injected from the task file: every command finite and inside every bound, the
event recorded and counted, the run goes on. Real plant, real solvers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wmm_qp.control.objectives import EndEffectorVelocity
from wmm_qp.errors import TaskFileError
from wmm_qp.faults import FAULT_BITS, FaultConfig, FaultInjector
from wmm_qp.records.metrics import BOUND_TOL
from wmm_qp.runtime.guard import (
    CONTROLLER_RAISED,
    IMPLAUSIBLE,
    NONFINITE,
    STALE,
)
from wmm_qp.runtime.run import run_task
from wmm_qp.sim.forces import ForceSchedule, ForceSegment
from wmm_qp.status import STATUS_CODES
from wmm_qp.task import load_task
from wmm_qp.testing import make

TASKS = Path(__file__).resolve().parent.parent / "tasks"
DURATION_S = 1.2
WINDOW = [0.4, 0.7]
PUSH = ForceSchedule([ForceSegment(0.1, DURATION_S, (0.0, 12.0, 0.0), ramp_s=0.2)])


@pytest.fixture(scope="module")
def base():
    return load_task(TASKS / "admittance_feae.toml").with_overrides(
        duration_s=DURATION_S, forces=PUSH
    )


def _run(task, robot):
    result = run_task(task, robot=robot)
    log = result.log
    assert log.n == task.n_ticks and not result.interrupted  # the run went on to the end
    assert np.all(np.isfinite(log["u_cmd"]))
    return result


def _assert_brakes(log, ticks):
    """Over a run of hold ticks the command decelerates monotonically and comes to rest."""
    speed = np.max(np.abs(log["u_cmd"][ticks]), axis=1)
    assert speed.size > 0
    assert np.all(np.diff(speed) <= 1e-12), "the hold accelerated"
    assert speed[-1] == 0.0, "the hold did not come to rest"


def _assert_bounded(result):
    """Every command is inside its bounds: the controller's own and the braking commands
    of fallbacks and holds alike (test_a_hold_brakes_within_the_per_tick_change_bounds)."""
    log, m = result.log, result.metrics
    assert m["nan_commands"] == 0
    assert np.max(log["bound_excess"], initial=0.0) <= BOUND_TOL
    assert m["joint_limit_violations"] == 0


def _assert_bounded_except_joint_limits(result):
    log = result.log
    assert result.metrics["nan_commands"] == 0
    own = (log["status"] != STATUS_CODES["fallback"]) & (
        log["status"] != STATUS_CODES["safety_stop"]
    )
    assert np.max(log["bound_excess"][own], initial=0.0) <= BOUND_TOL


def _window_ticks(task):
    t = np.arange(task.n_ticks) * task.control_dt_s
    return (t >= WINDOW[0]) & (t < WINDOW[1])


@pytest.mark.parametrize(
    ("faults", "bit", "code"),
    [({"stale_s": WINDOW}, "stale", STALE), ({"nan_s": WINDOW}, "nan", NONFINITE)],
)
def test_stale_and_nan_readings_are_refused_and_the_robot_holds_still(
    base, robot, faults, bit, code
):
    task = base.with_overrides(faults=faults)
    result = _run(task, robot)
    log, m = result.log, result.metrics
    _assert_bounded(result)
    window = _window_ticks(task)
    injected = log["fault_injected"].astype(int)
    np.testing.assert_array_equal((injected & FAULT_BITS[bit]) > 0, window)
    handled = log["fault_handled"].astype(int)
    np.testing.assert_array_equal(handled == code, window)
    assert m["fault_ticks"] == m["readings_refused"] == window.sum()
    _assert_brakes(log, window)  # brought to rest inside the acceleration bounds
    assert np.all(np.isfinite(log["f_adm_world_n"]))  # nothing NaN reached the admittance
    # the desired pose is frozen while held, and the loop resumes after the window
    x_d = log["x_d_m"]
    np.testing.assert_array_equal(
        x_d[window], np.broadcast_to(x_d[np.argmax(window) - 1], x_d[window].shape)
    )
    after = np.flatnonzero(~window & (np.arange(log.n) > np.flatnonzero(window)[-1]))
    assert np.any(np.abs(log["u_cmd"][after]) > 1e-3)  # moving again with the push
    assert m["ee_drift_max_m"] < 5e-3  # no catch-up jump


def test_a_torque_spike_beyond_the_actuators_reach_is_refused(base, robot):
    task = base.with_overrides(faults={"tau_spike_at_s": 0.5, "tau_spike_nm": 60.0})
    result = _run(task, robot)
    _assert_bounded(result)
    handled = result.log["fault_handled"].astype(int)
    assert result.metrics["fault_ticks"] == 1
    assert np.flatnonzero(handled == IMPLAUSIBLE).tolist() == [50]


def test_a_plausible_torque_spike_reaches_the_observer_and_the_command_stays_bounded(base, robot):
    task = base.with_overrides(faults={"tau_spike_at_s": 0.5, "tau_spike_nm": 20.0})
    clean = _run(base, robot).log
    result = _run(task, robot)
    _assert_bounded(result)
    log = result.log
    assert result.metrics["readings_refused"] == 0
    jump = np.abs(log["f_est_world_n"][50] - clean["f_est_world_n"][50]).max()
    assert jump > 5.0  # the spike is visible in the estimate ...
    dx_d = np.abs(log["x_d_m"][50:60] - clean["x_d_m"][50:60]).max()
    assert dx_d < 1e-3  # ... but the admittance's inertia moves the handle's goal < 1 mm


@pytest.mark.parametrize("solver", ["proxsuite", "daqp-hier"])  # default and own hierarchy
@pytest.mark.parametrize(
    "faults",
    [{"solver_raises_s": WINDOW}, {"infeasible_s": WINDOW}],
    ids=["solver_raises", "infeasible"],
)
def test_a_failing_or_infeasible_qp_gives_the_safe_fallback(base, robot, solver, faults):
    task = base.with_overrides(faults=faults, controller={"solver": solver})
    result = _run(task, robot)
    _assert_bounded(result)
    m = result.metrics
    window = _window_ticks(task)
    assert m["fault_ticks"] == window.sum()
    assert m["fallback_ticks"] == window.sum()  # counted, one per faulty tick
    assert m["ee_drift_max_m"] < 5e-3


def test_an_unexpected_solver_exception_is_caught_and_the_robot_holds_still(base, robot):
    faults = {"solver_raises_s": WINDOW, "solver_exception": "unexpected"}
    task = base.with_overrides(faults=faults, controller={"kind": "wqp"})
    result = _run(task, robot)
    _assert_bounded(result)
    window = _window_ticks(task)
    handled = result.log["fault_handled"].astype(int)
    np.testing.assert_array_equal(handled == CONTROLLER_RAISED, window)
    assert result.metrics["controller_exceptions"] == window.sum()
    _assert_brakes(result.log, window)


@pytest.mark.parametrize("perfect", [False, True], ids=["noisy", "noise_free"])
def test_at_the_stretched_singularity_the_damped_estimate_stays_bounded(base, robot, perfect):
    # Gen3 straight up: joints 1, 3, 5, 7 aligned, J_m of rank 1; noise-free, J_m J_m^T is
    # exactly singular (the undamped map raised there, and amplified 0.1 Nm of noise into
    # 10^3..10^4 N estimates that had to be withheld)
    task = base.with_overrides(q0=np.zeros(10))
    if perfect:
        task = task.with_overrides(realism=task.realism.perfect())
    result = _run(task, robot)
    _assert_bounded(result)
    m = result.metrics
    assert m["observer_exceptions"] == 0
    assert m["estimates_withheld"] == 0
    f_est = result.log["f_est_world_n"]
    assert np.all(np.isfinite(f_est))
    # the arm stays straight, sensor noise or not: nothing beyond the 12 N push is invented
    # (eq. 30 unbounded at the pole of H there bent it back and forth, and the model's
    # errors of that motion, mapped at the singularity, reached 3.5 times the push)
    assert np.linalg.norm(f_est, axis=1).max() < 1.5 * 12.0
    q = result.log["q"]
    assert np.linalg.norm(q[:, :2] - q[0, :2], axis=1).max() < 0.02
    assert m["torque_saturation_ticks"] == 0


def test_at_the_stretched_pose_feae_holds_the_arm_still(base, robot):
    # H has a pole there (H1 = 1/|W J_m^T a|^2, 2e6 at q = 0): eq. 30 unbounded asked
    # 4e11 rad/s, and the QP sent joints 5 and 7 from one speed bound to the other tick
    # by tick while the servo's joint 1/3 counter-rotation rang at the torque limits
    ctrl = make("hqp", robot=robot, stack=base.stack, feae=base.feae)
    q, x_d = np.zeros(robot.nq), robot.fk(np.zeros(robot.nq))
    ee = EndEffectorVelocity(robot)
    ee.set_target(*x_d)
    dq_prev = np.zeros(robot.nq)
    for _ in range(300):
        out = ctrl.step(q, ee.twist_at(*robot.fk(q)), np.zeros(3))
        assert out.status != "fallback"
        assert np.abs(out.dq - dq_prev).max() < 0.05  # rad/s per tick (unbounded: 2.4)
        q, dq_prev = q + out.dq * ctrl.dt_s, out.dq
    assert np.abs(q[3:]).max() < 0.01  # H's supremum: FEAE keeps the arm straight


def test_from_the_stretched_pose_the_run_bends_out_smoothly_without_saturating_a_joint(base, robot):
    # the start's planned bend (runtime/ready_move.py) before the admittance follows
    result = _run(base.with_overrides(q0=np.zeros(10), duration_s=3.0), robot)
    m, u_arm = result.metrics, result.log["u_cmd"][:, 4:]
    assert m["torque_saturation_ticks"] == 0 and m["fallback_ticks"] == 0
    assert np.abs(np.diff(u_arm, axis=0)).max() < 0.05  # rad/s per tick
    assert result.log.meta["ready_move_s"] < 2.5
    bent = result.log["t_s"] >= result.log.meta["ready_move_s"]
    assert np.abs(result.log["q"][bent, 6]).min() > 0.5  # joint 4 bent, and it stays so


def test_joints_at_their_limits_stay_inside_them_with_qp_controllers(base, robot):
    q0 = base.q0.copy()
    limited = np.flatnonzero(np.isfinite(robot.q_upper))
    for j in limited:  # every limited arm joint 0.01 rad inside its nearer limit
        q0[j] = robot.q_upper[j] - 0.01 if q0[j] > 0 else robot.q_lower[j] + 0.01
    for kind in ("hqp", "wqp"):
        result = _run(base.with_overrides(q0=q0, controller={"kind": kind}), robot)
        _assert_bounded(result)
        q = result.log["q"][:, limited]
        assert np.all(q <= robot.q_upper[limited]) and np.all(q >= robot.q_lower[limited])


def test_a_200n_push_is_followed_within_every_bound(base, robot):
    # the estimate check would hold the robot at 80 N: raised, to see the bounds at work
    task = base.with_overrides(
        forces=ForceSchedule([ForceSegment(0.1, DURATION_S, (0.0, 200.0, 0.0), ramp_s=0.2)]),
        observer={"force_max_n": 1000.0, "onset_rate_max_n_s": 1e5},
    )
    result = _run(task, robot)
    log, m = result.log, result.metrics
    _assert_bounded_except_joint_limits(result)
    w_max = robot.params.wheel_speed_max_rad_s
    assert np.abs(log["u_cmd"][:, :4]).max() <= w_max + 1e-6
    assert np.all(np.abs(log["u_cmd"][:, 4:]) <= np.asarray(robot.params.dq_max_rad_s) + 1e-6)
    # 200 N at the handle is beyond what the joints can hold: the plant saturates (counted)
    assert m["torque_saturation_ticks"] > 0


def test_fault_windows_are_validated_with_the_file_and_key(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text("duration_s = 1.0\n[faults]\nstale_s = [0.8, 0.2]\n")
    with pytest.raises(TaskFileError, match=r"t\.toml: faults\.stale_s: must end after"):
        load_task(path)
    path.write_text('duration_s = 1.0\n[faults]\nsolver_exception = "boom"\n')
    with pytest.raises(TaskFileError, match="faults.solver_exception: must be one of"):
        load_task(path)


def test_the_injector_mask_follows_the_windows():
    inj = FaultInjector(FaultConfig(stale_s=(0.1, 0.2), tau_spike_at_s=0.15, tau_spike_nm=3.0))
    assert inj.mask(0.05) == 0
    assert inj.mask(0.1) == FAULT_BITS["stale"]
    assert inj.mask(0.155) == FAULT_BITS["stale"] | FAULT_BITS["tau_spike"]
    assert inj.mask(0.2) == 0
    assert not FaultConfig().any and FaultConfig(nan_s=(0.0, 1.0)).any


def test_a_hold_brakes_within_the_per_tick_change_bounds(base, robot):
    # a refused reading while moving: the loop sends the controller's braking command
    result = _run(base.with_overrides(faults={"stale_s": WINDOW}), robot)
    assert result.metrics["command_bound_violations"] == 0


def test_a_plant_that_diverges_under_pinv_stops_the_run_there_and_the_recording_says_so(
    robot, tmp_path
):
    from wmm_qp.apps.campaign import CampaignSpec, make_scenario
    from wmm_qp.records.inspection import inspect_recording

    # campaign seed 0, run 176: the arm stretched straight up, a 11 N push, a 23 N
    # payload; eq. 2 with the paper's eq. 30, whose dq_N is unbounded at the pole of H
    # there, flails the arm (joints at 50-100 rad/s). Since the base is driven (it takes
    # joint 1's reaction) that alone no longer breaks MuJoCo; with a physics step as long
    # as the control period (10 ms, where the servo's explicit K_p is unstable on the
    # light wrist) it does, at about 1.4 s
    spec = CampaignSpec(runs=200, seed=0, controller="pinv")
    base = load_task(spec.base_task)
    task, desc = make_scenario(spec, 176, base, robot)
    assert desc["start"] == "stretched"
    # the estimate check, the top speed and FEAE's rise bound now stop eq. 2 first:
    # lifted, to reach the plant; and the NDOB's X kept where it was built (rebuilt as the
    # arm moves, the estimate keeps eq. 2 from the pole here)
    task = task.with_overrides(
        observer={
            "residual_max": 1e9,
            "force_max_n": 1e4,
            "onset_rate_max_n_s": 1e6,
            "x_reseat_tol": 0.0,
        },
        admittance={"max_speed_m_s": 10.0},
        feae={"rise_max_per_s": 0.0},
    )
    rrd = tmp_path / "diverged.rrd"
    coarse = task.with_overrides(plant={"physics_dt_s": task.control_dt_s})
    result = run_task(coarse, robot=robot, rrd_path=rrd)
    m = result.metrics
    assert m["plant_diverged_s"] is not None and not result.interrupted
    assert result.log.n < task.n_ticks  # stopped at that tick, not run on from a reset state
    # the last row is the tick before the step that diverged
    assert abs(result.log["t_s"][result.log.n - 1] - m["plant_diverged_s"]) < 0.05
    _, inspected = inspect_recording(rrd)
    assert inspected["plant_diverged_s"] == m["plant_diverged_s"]
    # the same scenario under hqp, with the default 1 ms step, stays stable to the end
    hqp = run_task(task.with_overrides(controller={"kind": "hqp"}), robot=robot)
    assert hqp.metrics["plant_diverged_s"] is None and hqp.log.n == task.n_ticks
    assert hqp.metrics["torque_saturation_ticks"] == 0
