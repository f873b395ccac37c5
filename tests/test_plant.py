"""The MuJoCo plant: base kinematics through P, servo hold, handle forces, saturation, noise."""

from __future__ import annotations

import numpy as np
import pytest

from wmm_qp.sim import PlantConfig, RealismConfig, make_plant
from wmm_qp.sim.forces import ForceSchedule, ForceSegment

CLEAN = RealismConfig().perfect()


def _run(plant, u, n_ticks):
    for _ in range(n_ticks):
        plant.command(u)
        plant.step()


def test_base_follows_wheel_commands_through_P_along_the_exact_arc(robot):
    plant = make_plant(robot=robot, realism_cfg=CLEAN, control_dt_s=0.01)
    a_max = robot.params.wheel_accel_max_rad_s2
    u = np.zeros(11)
    u[:4] = [2.0, 3.0, -1.0, 0.5]
    # the wheels ramp toward the command at a_max: after one tick each is a_max dt closer
    _run(plant, u, 1)
    u_ramp = np.clip(u[:4], -a_max * 0.01, a_max * 0.01)
    q = plant.truth().q
    np.testing.assert_allclose(plant.read().dq[:3], robot.base_constraint(q) @ u_ramp, atol=1e-12)
    _run(plant, u, 29)  # 0.3 s: every wheel has reached its command (3 rad/s at 15 rad/s^2)
    q1, t1 = plant.truth().q, plant.truth().t_s
    _run(plant, u, 100)  # 1 s more
    # constant wheel speeds: constant body-frame twist (v_x, v_y, w) = J_B u, from q1
    vx, vy, w = robot.base.J_B @ u[:4]
    T = plant.truth().t_s - t1
    x = (vx * np.sin(w * T) + vy * (np.cos(w * T) - 1.0)) / w
    y = (vx * (1.0 - np.cos(w * T)) + vy * np.sin(w * T)) / w
    c, s = np.cos(q1[2]), np.sin(q1[2])
    q = plant.truth().q
    expected = q1[:3] + [c * x - s * y, s * x + c * y, w * T]
    np.testing.assert_allclose(q[:3], expected, atol=1e-6)
    np.testing.assert_allclose(plant.read().dq[:3], robot.base_constraint(q) @ u[:4], atol=1e-12)
    # the arm did not feel the base move (Assumption 1): it holds q0
    assert np.max(np.abs(q[3:] - robot.q0[3:])) < 1e-4


def test_arm_follows_the_commanded_joint_velocity(robot):
    plant = make_plant(robot=robot, realism_cfg=CLEAN, control_dt_s=0.01)
    u = np.zeros(11)
    u[4:] = [0.1, -0.05, 0.1, 0.05, -0.1, 0.1, 0.2]
    _run(plant, u, 100)
    expected = robot.q0[3:] + 1.0 * u[4:]
    assert np.max(np.abs(plant.truth().q[3:] - expected)) < 5e-3


def test_servo_holds_against_a_handle_force_with_torque_equal_to_gravity_minus_JT_f(robot):
    f = np.array([6.0, -8.0, -12.0])
    forces = ForceSchedule([ForceSegment(0.0, 10.0, tuple(f), ramp_s=0.2)])
    cfg = PlantConfig(friction=False)
    plant = make_plant(robot=robot, plant_cfg=cfg, realism_cfg=CLEAN, forces=forces)
    _run(plant, np.zeros(11), 150)
    tr = plant.truth()
    np.testing.assert_allclose(tr.f_ext_world_n, f)
    J_m = robot.jacobian(tr.q)[:3, 3:]
    expected = robot.gravity(tr.q[3:]) - J_m.T @ f  # statics: tau_m + J^T f = g
    np.testing.assert_allclose(plant.read().tau_m_nm, expected, atol=2e-3)


def test_a_saturated_joint_shows_in_the_measured_torque_and_the_count(robot):
    forces = ForceSchedule([ForceSegment(0.3, 10.0, (0.0, 0.0, -40.0), ramp_s=0.2)])
    plant = make_plant(robot=robot, realism_cfg=CLEAN, forces=forces, control_dt_s=0.01)
    flagged = np.zeros(7, dtype=int)
    for _ in range(100):
        plant.command(np.zeros(11))
        plant.step()
        flagged += plant.truth().saturated
    tau_m = plant.read().tau_m_nm
    assert plant.saturation_ticks[1] > 0
    assert abs(tau_m[1]) == pytest.approx(robot.params.tau_lim_nm[1])
    np.testing.assert_array_equal(plant.saturation_ticks, flagged)
    assert np.all(np.abs(tau_m) <= robot.params.tau_lim_nm + 1e-12)
    # before the push nothing saturated: the count is of ticks, not of physics steps
    assert plant.saturation_ticks[1] <= 100 - 30


def test_no_external_force_means_no_saturation_and_the_arm_stays_at_q0(robot):
    plant = make_plant(robot=robot, control_dt_s=0.01)
    _run(plant, np.zeros(11), 100)
    assert not plant.saturation_ticks.any()
    assert np.max(np.abs(plant.truth().q[3:] - robot.q0[3:])) < 1e-3


def test_sensor_noise_has_the_configured_sigmas_and_zero_mean(robot):
    real = RealismConfig(tau_noise_nm=0.1, dq_noise_rad_s=0.005, q_noise_rad=2e-4, jitter_s=0.0)
    plant = make_plant(robot=robot, realism_cfg=real)
    tr = plant.truth()
    reads = [plant.read() for _ in range(3000)]
    for field, sigma, exact in (
        ("tau_m_nm", 0.1, tr.tau_applied_nm),
        ("dq", 0.005, tr.dq[3:]),
        ("q", 2e-4, tr.q[3:]),
    ):
        v = np.array([getattr(r, field) for r in reads])
        err = (v[:, -7:] if field != "tau_m_nm" else v) - exact
        assert np.std(err) == pytest.approx(sigma, rel=0.03)
        assert abs(np.mean(err)) < 4 * sigma / np.sqrt(err.size)
    # the base state (odometry) is exact
    assert all(np.array_equal(r.q[:3], tr.q[:3]) for r in reads[:10])


def test_clean_sensors_read_the_exact_state(robot):
    plant = make_plant(robot=robot, realism_cfg=CLEAN)
    _run(plant, np.zeros(11), 5)
    r, tr = plant.read(), plant.truth()
    np.testing.assert_array_equal(r.q, tr.q)
    np.testing.assert_array_equal(r.dq, tr.dq)
    np.testing.assert_array_equal(r.tau_m_nm, tr.tau_applied_nm)


def test_jitter_varies_the_tick_length_about_the_period_and_the_clock_never_drifts(robot):
    real = CLEAN.__class__(**{**CLEAN.__dict__, "jitter_s": 0.002})
    plant = make_plant(robot=robot, realism_cfg=real, control_dt_s=0.01)
    times = []
    for _ in range(3000):
        plant.step()
        times.append(plant.read().t_s)
    times = np.array(times)
    periods = np.diff(times)
    assert np.std(periods) > 0.002 and periods.min() >= 0.001
    # each tick's instant is its nominal time moved by at most 4 steps (the ticks keep
    # their order), a random walk of the period would have left it ~0.15 s off by now
    offset = times - 0.01 * np.arange(1, 3001)
    assert np.abs(offset).max() <= 0.004 + 1e-12
    assert abs(offset.mean()) < 3 * 0.002 / np.sqrt(offset.size)


@pytest.mark.parametrize("rate_hz", [100, 250, 500, 1000])
def test_the_force_each_tick_sees_is_the_schedules_at_the_logged_time(rate_hz):
    # with the default jitter: at 1 kHz it used to floor each tick at one 1 ms step and
    # ran the plant's clock (and the forces on it) 19.7% ahead of the controller's
    from pathlib import Path

    from wmm_qp.runtime.run import run_task
    from wmm_qp.task import load_task

    dt = 1.0 / rate_hz
    forces = ForceSchedule([ForceSegment(0.1, 0.9, (0.0, 8.0, -12.0), ramp_s=0.3)])
    task = load_task(Path(__file__).resolve().parent.parent / "tasks" / "force_estimation.toml")
    task = task.with_overrides(duration_s=1.0, control_dt_s=dt, forces=forces)
    log = run_task(task).log
    t = log["t_s"]
    assert log.n == rate_hz and np.all(np.diff(t) > 0)
    expected = np.array([forces.force_at(ti) for ti in t])
    np.testing.assert_array_equal(log["f_true_world_n"], expected)
    # the logged instants are the controller's i dt, within the jitter's whole steps
    k = round(dt / task.plant.physics_dt_s)
    offset = t - dt * np.arange(log.n)
    assert np.abs(offset).max() <= (k - 1) // 2 * task.plant.physics_dt_s + 1e-12
    # 1 ms steps: at 500 Hz and 1 kHz a tick of one or two steps cannot be moved
    assert bool(np.any(offset != 0.0)) == (k >= 3)


def test_friction_holds_a_joint_at_rest_until_the_load_exceeds_f_s(robot):
    # servo off on joint 1 (vertical axis: no gravity), a small torque via a force
    d = PlantConfig()
    cfg = PlantConfig(
        servo_kp_nm_rad=(0.0,) + d.servo_kp_nm_rad[1:],
        servo_ki_nm_rad_s=(0.0,) + d.servo_ki_nm_rad_s[1:],
    )
    p, _ = robot.fk(robot.q0)
    lever = np.hypot(p[0], p[1])
    small = 0.5 * cfg.friction_fs_nm[0] / lever  # N, sideways: half the static friction
    forces = ForceSchedule([ForceSegment(0.0, 5.0, (0.0, small, 0.0), ramp_s=0.1)])
    plant = make_plant(robot=robot, plant_cfg=cfg, realism_cfg=CLEAN, forces=forces)
    _run(plant, np.zeros(11), 100)
    assert abs(plant.truth().q[3] - robot.q0[3]) < 5e-3
    forces = ForceSchedule([ForceSegment(0.0, 5.0, (0.0, 8 * small, 0.0), ramp_s=0.1)])
    plant = make_plant(robot=robot, plant_cfg=cfg, realism_cfg=CLEAN, forces=forces)
    _run(plant, np.zeros(11), 100)
    assert abs(plant.truth().q[3] - robot.q0[3]) > 2e-2


def test_command_of_the_wrong_size_or_not_finite_is_refused(robot):
    plant = make_plant(robot=robot)
    with pytest.raises(ValueError, match="11"):
        plant.command(np.zeros(10))
    with pytest.raises(ValueError, match="finite"):
        plant.command(np.full(11, np.nan))


def test_collision_detection_is_off_only_where_no_two_geoms_can_touch(robot):
    import copy

    import mujoco

    off = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    plant = make_plant(robot=robot, realism_cfg=CLEAN, control_dt_s=0.01)
    assert plant.model.opt.disableflags & off  # the robot's geoms collide with nothing
    touching = copy.copy(robot)
    touching.mj_model = copy.deepcopy(robot.mj_model)
    forearm = int(np.flatnonzero(touching.mj_model.geom_bodyid > 0)[-1])
    touching.mj_model.geom_contype[forearm] = 1  # now it can touch the floor
    plant = make_plant(robot=touching, realism_cfg=CLEAN, control_dt_s=0.01)
    assert not plant.model.opt.disableflags & off
