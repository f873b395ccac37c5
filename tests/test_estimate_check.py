"""The estimate check: a torque-sensor bias or a contact off the handle stops the robot
following; real pushes, payloads and stumbles do not trip it. Real plant, real solvers."""

from __future__ import annotations

import numpy as np
import pytest

from wmm_qp.estimation import ObserverConfig
from wmm_qp.paths import TASKS_DIR
from wmm_qp.records.runlog import RunLog
from wmm_qp.runtime.estimate_check import MAGNITUDE, ONSET, RESIDUAL, EstimateCheck
from wmm_qp.runtime.guard import ESTIMATE_HELD
from wmm_qp.runtime.pipeline import Pipeline
from wmm_qp.runtime.run import run_task
from wmm_qp.runtime.simulation import Simulation
from wmm_qp.sim.forces import ForceSchedule, ForceSegment
from wmm_qp.task import load_task

BIAS_30NM_JOINT_2 = {
    "tau_spike_at_s": 0.0,
    "tau_spike_duration_s": 5.0,
    "tau_spike_joint": 2,
    "tau_spike_nm": 30.0,
}


def _travel_m(log) -> float:
    x = log["x_ee_m"][:, :2]
    return float(np.max(np.linalg.norm(x - x[0], axis=1)))


@pytest.fixture(scope="module")
def campaign():
    return load_task(TASKS_DIR / "campaign.toml")


def test_a_30nm_bias_on_joint_2_with_nobody_touching_moves_the_robot_under_1cm(campaign, robot):
    task = campaign.with_overrides(duration_s=6.0, faults=BIAS_30NM_JOINT_2)
    result = run_task(task, robot=robot)
    m, log = result.metrics, result.log
    assert np.nanmax(np.linalg.norm(log["f_est_world_n"], axis=1)) > 50.0  # it looks like a push
    assert m["estimate_check_trips"] >= 1 and m["estimate_held_ticks"] > 100
    assert _travel_m(log) < 0.01
    held = log["estimate_held"] > 0.5
    assert np.all(log["fault_handled"][held].astype(int) & ESTIMATE_HELD)


def test_the_bias_under_a_payload_and_a_small_push_does_not_drive_the_robot(campaign, robot):
    # a 30 N payload and a 5 N sideways push, which alone move the cane a few cm
    forces = ForceSchedule(
        [
            ForceSegment(0.0, 6.0, (0.0, 0.0, -30.0), ramp_s=0.5, kind="payload"),
            ForceSegment(0.0, 6.0, (0.0, 5.0, 0.0), ramp_s=0.5, kind="user"),
        ]
    )
    task = campaign.with_overrides(duration_s=6.0, forces=forces, faults=BIAS_30NM_JOINT_2)
    log = run_task(task, robot=robot).log
    assert _travel_m(log) < 0.05
    speed = np.linalg.norm(np.diff(log["x_ee_m"][:, :2], axis=0), axis=1) / task.control_dt_s
    assert speed.max() < 0.1


def _pipeline_with_forearm_push(robot, on_forearm: bool, force_n=(40.0, 0.0, 0.0)):
    """The campaign's base task at q_feae with a horizontal push from 1.5 s: on the forearm
    body (through MuJoCo's xfrc_applied, which the plant leaves alone for other bodies)
    or, for comparison, at the handle (the task's forces)."""
    base = load_task(TASKS_DIR / "campaign.toml").with_overrides(
        duration_s=4.0, realism={"seed": 3}
    )
    if not on_forearm:
        base = base.with_overrides(
            forces=ForceSchedule([ForceSegment(1.5, 4.0, force_n, ramp_s=0.3)])
        )
    pipe = Pipeline(base, robot)
    sim = Simulation(pipe)
    log = RunLog(base.n_ticks)
    forearm = pipe.plant.model.body("forearm_link").id
    for i in range(base.n_ticks):
        t = i * base.control_dt_s
        if on_forearm:
            ramp = min(1.0, max(0.0, (t - 1.5) / 0.3))
            pipe.plant.data.xfrc_applied[forearm, :3] = ramp * np.asarray(force_n)
        sim.tick(i, log)
    sim.complete(log)
    return log


def test_a_push_on_the_forearm_is_detected_and_the_same_push_at_the_handle_is_followed(robot):
    arm = _pipeline_with_forearm_push(robot, on_forearm=True)
    handle = _pipeline_with_forearm_push(robot, on_forearm=False)
    assert np.nanmax(arm["residual"]) > 2.0 * np.nanmax(handle["residual"])
    assert np.any(arm["estimate_held"] > 0.5)
    assert not np.any(handle["estimate_held"] > 0.5)
    assert _travel_m(handle) > 0.05  # the handle push leads the cane


def _check(**options) -> EstimateCheck:
    return EstimateCheck(ObserverConfig(**options), 0.01)


def test_the_check_trips_on_each_test_and_releases_after_a_quiet_second():
    c = _check()
    assert c.check(0.0, np.zeros(3), 0.5) == 0 and not c.held  # not yet: it must persist
    t = 0.0
    while not c.held:
        t += 0.01
        bits = c.check(t, np.zeros(3), 0.5)
    assert bits == RESIDUAL and t == pytest.approx(0.1)
    f = np.zeros(3)
    for k in range(1, 150):  # consistent and quiet: released after check_release_s
        t = 0.01 * k
        c.check(t + 0.1, f, 0.02)
    assert not c.held and c.trips == 1
    assert c.check(t + 0.2, np.array([0.0, 160.0, 0.0]), 0.02) & MAGNITUDE
    c = _check()
    for k in range(20):  # 60 N sideways in 0.1 s: 600 N/s
        bits = c.check(0.01 * k, np.array([0.0, 6.0 * min(k, 10), 0.0]), 0.01)
    assert c.trips == 1 and ONSET & c.check(0.2, np.array([0.0, 120.0, 0.0]), 0.01)


@pytest.mark.parametrize("lateral_n", [0.0, 15.0, -25.0])
def test_a_fast_downward_load_is_held_to_its_own_onset_rate(lateral_n):
    # a user falling onto the cane: 60 N down in 0.1 s (600 N/s) with a little sideways
    c = _check()
    for k in range(20):
        s = min(k, 10) / 10.0
        bits = c.check(0.01 * k, np.array([0.0, lateral_n * s, -60.0 * s]), 0.01)
        assert not bits & ONSET
    # 120 N more down within 0.1 s (1200 N/s) is beyond a fall: tripped
    tripped = 0
    for k in range(20, 31):
        s = min(k - 20, 10) / 10.0
        tripped |= c.check(0.01 * k, np.array([0.0, lateral_n, -60.0 - 120.0 * s]), 0.01)
    assert tripped & ONSET and c.trips == 1
    # the same 600 N/s upward (a load that lifts the handle) counts against 500 N/s
    c = _check()
    tripped = 0
    for k in range(20):
        tripped |= c.check(0.01 * k, np.array([0.0, 0.0, 6.0 * min(k, 10)]), 0.01)
    assert tripped & ONSET


@pytest.mark.parametrize("lean_n", [(0.0, 0.0, -60.0), (30.0, 0.0, -75.0), (-10.0, 20.0, -95.0)])
def test_a_lean_let_go_at_once_unloads_at_the_downward_rate_and_a_pull_past_zero_does_not(
    lean_n,
):
    lean = np.array(lean_n)
    c = _check()
    for k in range(150):  # the lean builds over a second
        c.check(0.01 * k, lean * min(1.0, k / 100.0), 0.01)
    assert not c.held
    # let go: the vertical load gone in 0.1 s (600-950 N/s), the lateral part with it
    for k in range(150, 171):
        s = max(0.0, 1.0 - (k - 150) / 10.0)
        bits = c.check(0.01 * k, lean * s, 0.01)
        assert not bits & ONSET, (k, c.down_rate_n_s, c.rate_n_s)
    # the same release carried on to an upward pull as large: the pull counts against 500 N/s
    c = _check()
    for k in range(150):
        c.check(0.01 * k, lean * min(1.0, k / 100.0), 0.01)
    tripped = 0
    for k in range(150, 171):
        s = max(-1.0, 1.0 - 2.0 * (k - 150) / 10.0)  # the rest: 600-950 N/s up
        tripped |= c.check(0.01 * k, np.array([0.0, 0.0, lean[2] * s]), 0.01)
    assert tripped & ONSET


@pytest.mark.parametrize(
    "f_n",
    [(30.0, 0.0, -110.0), (-40.0, 25.0, -120.0), (0.0, 60.0, -95.0)],  # falls onto the cane
)
def test_a_fall_onto_the_cane_within_150_n_is_no_magnitude_fault_and_a_larger_force_is(f_n):
    c = _check()
    f = np.array(f_n)
    for k in range(100):  # reached over a second: no onset either
        bits = c.check(0.01 * k, f * min(1.0, k / 100.0), 0.01)
    assert not bits & MAGNITUDE and not c.held
    assert c.check(1.01, f * 160.0 / np.linalg.norm(f), 0.01) & MAGNITUDE


def test_a_held_robot_stays_held_while_the_estimate_stays_above_the_deadband():
    c = _check()
    c.check(0.0, np.array([0.0, 0.0, 0.0]), 0.01)
    c.check(0.01, np.array([0.0, 170.0, 0.0]), 0.01)  # implausibly large
    for k in range(2, 300):
        c.check(0.01 * k, np.array([5.0, 0.0, 0.0]), 0.01)  # consistent, but a lean
    assert c.held


@pytest.mark.parametrize("stumble", [False, True])
def test_pushes_payloads_and_a_stumble_do_not_trip_the_check(robot, stumble):
    if stumble:
        task = load_task(TASKS_DIR / "stumble.toml").with_overrides(duration_s=12.0)
    else:  # the campaign's heaviest: 30 N in 0.3 s after a 15 N push in 0.2 s
        forces = ForceSchedule(
            [
                ForceSegment(0.5, 2.0, (15.0, 0.0, 0.0), ramp_s=0.2),
                ForceSegment(2.5, 4.0, (0.0, 0.0, -30.0), ramp_s=0.3, kind="payload"),
            ]
        )
        task = load_task(TASKS_DIR / "campaign.toml").with_overrides(duration_s=4.0, forces=forces)
    m = run_task(task, robot=robot).metrics
    assert m["estimate_check_trips"] == 0 and m["estimate_held_ticks"] == 0
    assert m["residual_max"] < 0.5 * ObserverConfig().residual_max


def test_a_safety_stop_is_said_aloud_with_its_figures_and_is_no_qp_failure(capsys):
    # a 30 Nm bias on joint 2 from 0.5 s, nobody touching: it used to end in silence,
    # exit 0, its held ticks counted as QP failures
    import json

    from wmm_qp.apps import cli
    from wmm_qp.apps.session import EXIT_SAFETY_STOP

    bias = ["tau_spike_at_s=0.5", "tau_spike_duration_s=5", "tau_spike_joint=2",
            "tau_spike_nm=30"]  # fmt: skip
    sets = [a for b in bias for a in ("--set", f"faults.{b}")]
    task = str(TASKS_DIR / "campaign.toml")
    rc = cli.main(["run", task, *sets, "--duration", "1.5", "--no-rrd", "--quiet", "--json"])
    out, err = capsys.readouterr()
    m = json.loads(out)
    assert rc == EXIT_SAFETY_STOP
    (stop,) = m["safety_stops"]
    assert 0.5 < stop["t_s"] < 0.6 and stop["released_s"] is None
    assert stop["figures"] and all(f["value"] > f["limit"] for f in stop["figures"])
    line = next(s for s in err.splitlines() if s.startswith("safety stop at t = "))
    f = stop["figures"][0]
    assert f"{stop['t_s']:.3f} s" in line and f"{f['value']:.3g} {f['unit']}" in line
    assert f"limit {f['limit']:.3g}" in line and ("joint" in f or f"axis {f['axis']}" in line)
    assert m["qp_failures"] == 0 and m["fallback_ticks"] == 0
    assert m["estimate_held_ticks"] > 50


def test_a_push_on_the_forearm_stops_the_robot_on_the_residual_of_a_joint(robot):
    from wmm_qp.status import STATUS_CODES

    log = _pipeline_with_forearm_push(robot, on_forearm=True)
    stops = log.meta["safety_stops"]
    assert stops and stops[0]["t_s"] > 1.5
    residual = [f for s in stops for f in s["figures"] if f["test"] == "residual"]
    assert residual and all(1 <= f["joint"] <= 7 and f["value"] > f["limit"] for f in residual)
    held = log["estimate_held"] > 0.5
    assert np.all(log["status"][held] == STATUS_CODES["safety_stop"])


def test_an_elbow_that_meets_a_shelf_stops_the_robot_within_a_fifth_of_a_second(robot):
    # led forward under a shelf with the collision constraint off: the forearm's top
    # meets the shelf's edge, in the physics; the contact loads the joints away from
    # the handle, and the check stops the robot before it presses on
    from wmm_qp.robot.obstacle import Obstacle

    shelf = Obstacle("shelf", "box", (0.85, 0.0, 0.6), (0.4, 0.6, 0.02))
    push = ForceSchedule([ForceSegment(0.5, 3.0, (12.0, 0.0, 0.0), ramp_s=0.5)])
    task = load_task(TASKS_DIR / "campaign.toml").with_overrides(
        duration_s=3.0, forces=push, obstacles=(shelf,),
        stack={"collision": {"enabled": False}, "feae": {"base_yaw_weight": 1e4}},
    )  # fmt: skip
    result = run_task(task, robot=robot)
    m, log = result.metrics, result.log
    parts = set(m["contact_bodies"])
    assert parts and parts.isdisjoint({"mobile_base", "handle"})  # an arm link alone
    touching = np.flatnonzero(np.nan_to_num(log["contact_force_n"]).any(axis=1))
    first = log["t_s"][touching[0]]
    (stop,) = m["safety_stops"]
    assert 0.0 <= stop["t_s"] - first < 0.2
    x = log["x_ee_m"][touching[0] :, :2]
    assert np.max(np.linalg.norm(x - x[0], axis=1)) < 0.01


@pytest.mark.parametrize(("joint", "bias_nm"), [(5, 20.0), (1, 40.0), (2, 30.0), (6, 15.0)])
def test_a_safety_stop_on_a_biased_torque_sensor_brings_the_robot_to_rest(joint, bias_nm):
    # the brake must not read the doubted sensor as a joint past its limit (it then kept
    # the previous command, and the handle went on at it for the whole stop)
    faults = {"tau_spike_at_s": 0.0, "tau_spike_duration_s": 2.0, "tau_spike_joint": joint,
              "tau_spike_nm": bias_nm, "tau_spike_ramp_s": 0.0}  # fmt: skip
    task = load_task(TASKS_DIR / "campaign.toml").with_overrides(
        duration_s=1.5, faults=faults, forces=ForceSchedule([])
    )
    result = run_task(task)
    log, stops = result.log, result.metrics["safety_stops"]
    assert stops, "the bias is caught"
    t = log["t_s"]
    after = t >= stops[0]["t_s"] + 0.4  # braked within the wheels' and joints' limits
    assert np.abs(log["u_cmd"][after]).max() < 1e-6
    xy = log["x_ee_m"][:, :2]
    assert np.linalg.norm(xy - xy[0], axis=1).max() < 0.03
