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


def test_the_driven_base_follows_wheel_commands_through_P_along_the_exact_arc(robot):
    # the base is driven by force-limited actuators now (a wall can stop it): in free
    # space it stays where the kinematic base of eq. 31 was, to a tenth of a millimetre
    plant = make_plant(robot=robot, realism_cfg=CLEAN, control_dt_s=0.01)
    a_max = robot.params.wheel_accel_max_rad_s2
    u = np.zeros(11)
    u[:4] = [2.0, 3.0, -1.0, 0.5]
    # the wheels ramp toward the command at a_max: after one tick each is a_max dt closer
    _run(plant, u, 1)
    u_ramp = np.clip(u[:4], -a_max * 0.01, a_max * 0.01)
    q = plant.truth().q
    np.testing.assert_allclose(plant.read().dq[:3], robot.base_constraint(q) @ u_ramp, atol=5e-4)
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
    np.testing.assert_allclose(q[:3], expected, atol=1e-4)
    np.testing.assert_allclose(plant.read().dq[:3], robot.base_constraint(q) @ u[:4], atol=1e-4)
    # the arm's servo holds it at q0 on the turning base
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
    import dataclasses

    import mujoco

    off = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    plant = make_plant(robot=robot, realism_cfg=CLEAN, control_dt_s=0.01)
    assert not plant.model.opt.disableflags & off  # the arm can touch the floor
    bare = copy.copy(robot)  # a robot file without a [collision] table
    bare.params = dataclasses.replace(robot.params, collision_geoms=(), self_pairs=())
    plant = make_plant(robot=bare, realism_cfg=CLEAN, control_dt_s=0.01)
    assert plant.model.opt.disableflags & off


def test_the_floor_holds_a_collapsing_arm_and_the_contact_is_reported(robot):
    # the arm reaching down beside the base, its handle 7 cm above the floor, pushed down
    # with 200 N: the joints saturate and the handle lands on the floor, not through it
    q0 = robot.q0.copy()
    q0[3], q0[4], q0[6], q0[8] = np.pi / 2, 2.2, 0.3, 0.0
    push = ForceSchedule([ForceSegment(0.2, 5.0, (0.0, 0.0, -200.0), ramp_s=0.2)])
    plant = make_plant(robot=robot, q0=q0, realism_cfg=CLEAN, forces=push, control_dt_s=0.01)
    floor_z = robot.mj_model.geom("floor").pos[2]
    grip = plant.model.geom("handle_grip")
    lowest, touched = np.inf, np.zeros(9)
    for _ in range(150):
        plant.command(np.zeros(11))
        plant.step()
        lowest = min(lowest, plant.data.geom_xpos[grip.id][2] - grip.size[0] - floor_z)
        touched = np.maximum(touched, plant.truth().contact_force_n)
    assert plant.saturation_ticks.any()
    assert -0.005 < lowest < 0.0  # MuJoCo's soft contact: millimetres deep
    assert touched[8] > 100.0 and not touched[:8].any()  # the handle, on the floor alone


def test_a_wall_stops_the_driven_base_with_its_drive_force_and_it_backs_off_unwound(robot):
    from wmm_qp.robot.obstacle import Obstacle

    wall = Obstacle("wall", "box", (1.0, 0.0, 0.0), (0.05, 2.0, 1.0))
    plant = make_plant(robot=robot, realism_cfg=CLEAN, control_dt_s=0.01, obstacles=(wall,))
    chassis = robot.mj_model.geom("chassis")
    front_m = chassis.pos[0] + chassis.size[0]  # the chassis' front, from the base origin
    forward = np.zeros(11)
    forward[:4] = 8.0  # 0.61 m/s straight ahead
    x, force = [], []
    for _ in range(300):
        plant.command(forward)
        plant.step()
        x.append(plant.truth().q[0])
        force.append(plant.truth().contact_force_n)
    x, force = np.array(x), np.array(force)
    assert x.max() + front_m < 0.95 + 0.005  # the wall's face at 0.95 m; soft contact
    assert abs(x[-1] - x[-50]) < 1e-4  # stopped
    # the handle, ahead of the chassis, and the chassis carry the drive's force, held
    assert force[-1, 0] > 10.0 and force[-1, 8] > 10.0 and not force[-1, 1:8].any()
    limit = plant.cfg.base_force_max_n
    assert 0.95 * limit < force[-50:].sum(axis=1).mean() < 1.05 * limit
    back = forward.copy()
    back[:4] = -8.0
    # the wheels' ramp (15 rad/s^2) turns at 0.53 s: 0.1 s later the base has left the
    # wall (no integral wound up behind it holds it there)
    for _ in range(63):
        plant.command(back)
        plant.step()
    assert x[-1] - plant.truth().q[0] > 0.002
