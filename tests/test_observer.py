"""Force observers: convergence, the choice of X, stability, deadband, tare."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from wmm_qp.errors import UnknownChoiceError
from wmm_qp.estimation import ObserverConfig, deadband, make_observer, ndob_poles
from wmm_qp.sim import FrictionParams, PlantConfig, RealismConfig, make_plant
from wmm_qp.sim.forces import ForceSchedule, ForceSegment
from wmm_qp.sim.realism import perturbed_robot

CLEAN = RealismConfig().perfect()
F_CONST = np.array([8.0, -12.0, 15.0])  # within the torque limits at q0


def _run(robot, cfg, duration_s, forces, realism=CLEAN, dt=0.01, friction=False):
    plant = make_plant(
        robot=robot,
        plant_cfg=PlantConfig(friction=friction),
        realism_cfg=realism,
        forces=forces,
        control_dt_s=dt,
    )
    obs = make_observer(cfg, perturbed_robot(robot, realism), dt, FrictionParams.zero())
    out = []
    for _ in range(int(round(duration_s / dt))):
        r = plant.read()
        out.append((r.t_s, obs.update(r), plant.truth().f_ext_world_n))
        plant.command(np.zeros(11))
        plant.step()
    return out, obs


@pytest.mark.parametrize("kind", ["ndob", "momentum"])
def test_both_observers_converge_to_a_constant_handle_force_within_2pct_after_half_a_second(
    robot, kind
):
    forces = ForceSchedule([ForceSegment(0.2, 10.0, tuple(F_CONST), ramp_s=0.0)])
    out, _ = _run(robot, ObserverConfig(kind=kind), 1.5, forces)
    late = [e.f_world_n for t, e, _ in out if t >= 0.7]
    err = np.max([np.linalg.norm(f - F_CONST) for f in late])
    assert err < 0.02 * np.linalg.norm(F_CONST)
    early = [e.f_world_n for t, e, _ in out if 0.2 < t < 0.25]
    assert np.linalg.norm(early[0] - F_CONST) > 0.5 * np.linalg.norm(F_CONST)  # a real lag


def test_ndob_with_table1_X_has_not_converged_after_half_a_second(robot):
    forces = ForceSchedule([ForceSegment(0.2, 10.0, tuple(F_CONST), ramp_s=0.0)])
    cfg = ObserverConfig(x_kind="scalar", x_scalar=100.0)
    out, _ = _run(robot, cfg, 0.7, forces)
    assert np.linalg.norm(out[-1][1].f_world_n - F_CONST) > 0.2 * np.linalg.norm(F_CONST)


def test_table1_X_has_a_slowest_pole_far_below_1_per_second_and_inverse_mass_X_puts_all_at_20(
    robot,
):
    q_m = robot.q0[3:]
    M = robot.mass_matrix(q_m)
    poles_table1 = ndob_poles(M, 100.0 * np.eye(7))
    assert poles_table1[0] < 0.01 and poles_table1[-1] > 5.0
    poles = ndob_poles(M, np.linalg.inv(20.0 * M))
    np.testing.assert_allclose(poles, 20.0, rtol=1e-9)


def test_implicit_ndob_is_stable_with_poles_far_beyond_the_control_rate(robot):
    # X = 1e-3 I: poles up to ~8e5 1/s, 8000 times the 100 Hz control rate
    forces = ForceSchedule([ForceSegment(0.1, 10.0, tuple(F_CONST), ramp_s=0.0)])
    cfg = ObserverConfig(x_kind="scalar", x_scalar=1e-3)
    out, obs = _run(robot, cfg, 0.5, forces)
    assert obs.poles(robot.q0[3:])[-1] * 0.01 > 1000
    f = np.array([e.f_world_n for _, e, _ in out])
    assert np.all(np.isfinite(f))
    assert np.linalg.norm(f[-1] - F_CONST) < 0.02 * np.linalg.norm(F_CONST)


def test_observers_estimate_the_force_on_the_robot_with_the_schedules_sign(robot):
    forces = ForceSchedule([ForceSegment(0.0, 10.0, (0.0, 0.0, 15.0), ramp_s=0.1)])
    out, _ = _run(robot, ObserverConfig(), 1.0, forces)
    assert out[-1][1].f_world_n[2] == pytest.approx(15.0, rel=0.02)


def test_deadband_zeroes_each_axis_below_3N_and_keeps_the_others_unchanged():
    f = np.array([2.99, -3.5, -1.0])
    np.testing.assert_array_equal(deadband(f, 3.0), [0.0, -3.5, 0.0])


def test_tare_removes_the_static_bias_of_a_wrong_model(robot):
    real = dataclasses.replace(CLEAN, mass_error=0.2, seed=1)
    raw, _ = _run(robot, ObserverConfig(), 2.0, ForceSchedule(), realism=real)
    # a 20% mass error: a bias above the default tare limit, which the task then raises
    cfg = ObserverConfig(tare_s=1.0, tare_max_n=8.0)
    tared, obs = _run(robot, cfg, 2.0, ForceSchedule(), realism=real)
    assert obs.tared
    bias = np.linalg.norm(raw[-1][1].f_world_n)
    assert bias > 1.0
    assert np.linalg.norm(tared[-1][1].f_world_n) < 0.02 * bias


def test_a_hand_on_the_handle_during_the_tare_is_not_tared_out(robot):
    # a 12 N push held through the whole tare window, then let go: tared out, it would
    # read as -12 N from then on (the robot following a push nobody gives)
    forces = ForceSchedule([ForceSegment(0.2, 3.0, (0.0, 12.0, 0.0), ramp_s=0.1)])
    out, obs = _run(robot, ObserverConfig(tare_s=1.0), 4.0, forces)
    assert not obs.tared  # refused each time, then past its deadline
    held = np.array([e.f_world_n for t, e, _ in out if 1.0 <= t <= 2.9])
    np.testing.assert_allclose(held.mean(axis=0), [0.0, 12.0, 0.0], atol=0.3)
    after = np.array([e.f_world_n for t, e, _ in out if t >= 3.5])
    assert np.abs(after).max() < 0.5


def test_a_tare_within_its_limit_is_taken_and_one_beyond_it_refused(robot):
    real = dataclasses.replace(CLEAN, mass_error=0.2, seed=1)  # a bias of about 5 N
    _, strict = _run(robot, ObserverConfig(tare_s=1.0), 2.0, ForceSchedule(), realism=real)
    _, loose = _run(robot, ObserverConfig(tare_s=1.0, tare_max_n=8.0), 2.0, ForceSchedule(),
                    realism=real)  # fmt: skip
    assert not strict.tared and loose.tared


def test_friction_compensation_uses_the_observers_own_parameters(robot):
    fr = FrictionParams(np.full(7, 0.5), np.full(7, 0.7), np.full(7, 0.3), np.full(7, 0.02))
    obs = make_observer(ObserverConfig(friction_sign_velocity_rad_s=0.0), robot, 0.01, fr)
    dq = np.array([0.1, -0.2, 0.0, 0.05, -0.01, 0.3, -0.5])
    np.testing.assert_allclose(obs._friction(dq), fr.torque_nm(dq))
    off = make_observer(ObserverConfig(friction_compensation=False), robot, 0.01, fr)
    np.testing.assert_array_equal(off._friction(dq), np.zeros(7))


def test_unknown_observer_kind_names_the_valid_choices(robot):
    cfg = dataclasses.replace(ObserverConfig(), kind="kalman")
    with pytest.raises(UnknownChoiceError, match="momentum, ndob"):
        make_observer(cfg, robot, 0.01)


def test_a_shortened_force_estimation_experiment_tracks_the_first_push(robot):
    from wmm_qp.paths import TASKS_DIR
    from wmm_qp.runtime import run_task
    from wmm_qp.task import load_task

    res = run_task(load_task(TASKS_DIR / "force_estimation.toml").with_overrides(duration_s=6.0))
    f_true_max = np.max(np.abs(res.log["f_true_world_n"]), axis=0)
    m = res.metrics
    assert m["controller"] is None and f_true_max[2] > 15.0  # hold mode: the arm holds
    assert all(len(m[k]) == 3 for k in ("force_error_max_n", "force_error_rms_n"))
    # the estimate follows the z push: its error is a small part of the push
    assert m["force_error_max_n"][2] < 0.25 * f_true_max[2]


def test_force_map_is_the_plain_pseudoinverse_away_from_singularities_and_damped_near_one(robot):
    obs = make_observer(ObserverConfig(), robot, 0.01, FrictionParams.zero())
    rng = np.random.default_rng(7)
    for name in ("q0", "q_feae"):
        q = robot.params.configuration(name)
        J_m = robot.jacobian(q)[:3, 3:]
        f = rng.normal(0.0, 10.0, 3)
        # a pure handle force is recovered exactly: no damping where sigma_min >= 0.1 m
        np.testing.assert_allclose(obs.force_from_torque(q, J_m.T @ f), f, atol=1e-9)
    q = np.zeros(10)  # stretched straight up: J_m has rank 1
    for eps in (0.0, 1e-4, 1e-2):
        q[4] = q[6] = eps
        tau_noise = rng.normal(0.0, 0.1, 7)  # the sensor's noise, no force at all
        f = obs.force_from_torque(q, tau_noise)
        assert np.all(np.isfinite(f))
        assert np.linalg.norm(f) < 0.5 * np.linalg.norm(tau_noise) / 0.1 + 1e-9


def test_the_deadband_decides_on_the_low_passed_estimate_and_passes_a_real_push_raw():
    from wmm_qp.estimation import Deadband

    rng = np.random.default_rng(0)
    db = Deadband(3.0, 0.2, 0.3)
    below = [
        db.apply(np.array([2.5, 0.0, 0.0]) + rng.normal(0.0, 0.4, 3), 0.01) for _ in range(1000)
    ]
    # the paper's per-tick deadband lets about one tick in ten of the 2.5 N push through
    assert np.count_nonzero(np.array(below)[:, 0]) == 0
    per_tick = Deadband(3.0, 0.0, 0.0)
    assert sum(per_tick.apply(np.array([2.5, 0, 0]) + rng.normal(0, 0.4, 3), 0.01)[0] != 0
               for _ in range(1000)) > 50  # fmt: skip
    db.reset()
    push = [db.apply(np.array([0.0, 10.9, 0.0]), 0.01) for _ in range(20)]
    np.testing.assert_array_equal(push[-1], [0.0, 10.9, 0.0])  # raw, not shrunk
    assert next(k for k, f in enumerate(push) if f[1]) <= 7  # on after 0.07 s for a step


def _run_arm_moving_then_still(robot, cfg, move_until_s, duration_s, realism):
    """The hold plant with arm joints 2 and 3 driven at 5 mrad/s until ``move_until_s``
    (FEAE's start-up reconfiguration), then held; true friction, the observer's
    perturbed."""
    from wmm_qp.sim.realism import perturbed_friction

    plant_cfg = PlantConfig()
    plant = make_plant(
        robot=robot, plant_cfg=plant_cfg, realism_cfg=realism, forces=ForceSchedule()
    )
    fr = perturbed_friction(FrictionParams.from_config(plant_cfg), realism)
    obs = make_observer(cfg, perturbed_robot(robot, realism), 0.01, fr)
    out = []
    u = np.zeros(11)
    for _ in range(int(round(duration_s / 0.01))):
        r = plant.read()
        out.append((r.t_s, obs.update(r)))
        u[5:7] = 0.005 if r.t_s < move_until_s else 0.0
        plant.command(u)
        plant.step()
    return out, obs


def test_the_tare_waits_until_the_arm_is_still_so_no_friction_bias_stays(robot):
    real = dataclasses.replace(RealismConfig(), seed=2)
    out, obs = _run_arm_moving_then_still(robot, ObserverConfig(tare_s=1.0), 1.0, 4.5, real)
    assert obs.tared and obs.tare.taken_at_s > 1.0  # not while the joints moved
    late = np.array([e.f_world_n for t, e in out if t >= 3.0])
    # a tare over 0.5-1.0 s, while they moved, leaves 1.0-1.5 N (seeds 0-3); still, 0.2 N
    assert np.linalg.norm(late.mean(axis=0)) < 0.3


def _run_reconfiguring(robot, cfg, q_to, move_s, duration_s, forces):
    """The arm driven from q0 to ``q_to`` at constant joint speeds over ``move_s``, then
    held, under ``forces``; (t, estimate, true force) per tick and the observer."""
    plant = make_plant(
        robot=robot, plant_cfg=PlantConfig(friction=False), realism_cfg=CLEAN, forces=forces
    )
    obs = make_observer(cfg, robot, 0.01, FrictionParams.zero())
    rate = (q_to[3:] - robot.q0[3:]) / move_s
    u = np.zeros(11)
    out = []
    for _ in range(int(round(duration_s / 0.01))):
        r = plant.read()
        out.append((r.t_s, obs.update(r).f_world_n.copy(), plant.truth().f_ext_world_n))
        u[4:] = rate if r.t_s < move_s else 0.0
        plant.command(u)
        plant.step()
    return out, obs


@pytest.mark.parametrize("q_name", ["q_feae", "reach"])
def test_after_a_large_reconfiguration_the_ndob_keeps_its_bandwidth_and_its_estimate_has_no_step(
    robot, q_name
):
    q_to = robot.params.configuration("q_feae")
    if q_name == "reach":  # another member: shoulder and elbow opened, the wrist turned
        q_to = robot.q0.copy()
        q_to[[4, 6, 8]] += (0.6, -0.7, 0.9)
    # a force held through the move, then a 25 N step down once the arm stands still
    forces = ForceSchedule([
        ForceSegment(0.2, 10.0, tuple(F_CONST), ramp_s=0.0),
        ForceSegment(3.0, 10.0, (0.0, 0.0, -25.0), ramp_s=0.0),
    ])  # fmt: skip
    runs = {}
    for tol in (0.5, 0.0):
        out, obs = _run_reconfiguring(robot, ObserverConfig(x_reseat_tol=tol), q_to, 2.0, 3.6,
                                      forces)  # fmt: skip
        runs[tol] = (out, obs)
    (out, obs), (out0, obs0) = runs[0.5], runs[0.0]
    poles, poles0 = obs.poles(q_to[3:]), obs0.poles(q_to[3:])
    assert obs.reseats >= 1 and obs0.reseats == 0
    assert 20.0 / 1.5 - 1e-6 <= poles[0] and poles[-1] <= 20.0 / 0.5 + 1e-6
    assert poles0[0] < 20.0 / 1.5 or poles0[-1] > 20.0 / 0.5  # the fixed X has drifted
    # through the move the estimate follows the held force: no step where X is rebuilt
    moving = np.array([f for t, f, _ in out if 0.7 <= t < 2.0])
    assert np.max(np.linalg.norm(moving - F_CONST, axis=1)) < 0.1 * np.linalg.norm(F_CONST)
    assert np.max(np.linalg.norm(np.diff(moving, axis=0), axis=1)) < 0.5
    # the step at 3 s settles within 2.5% in 0.4 s at the new pose (poles 13-40 1/s)

    def settled_error(run):
        f_true = F_CONST + np.array([0.0, 0.0, -25.0])
        late = [f for t, f, _ in run if 3.4 <= t]
        return np.max([np.linalg.norm(f - f_true) for f in late]) / np.linalg.norm(f_true)

    assert settled_error(out) < 0.025
    assert settled_error(out0) > settled_error(out)


def test_a_swinging_push_passes_the_deadband_whole_not_cut_after_each_zero_crossing():
    # 10 N at 0.5 Hz in x: a signed low-pass (32 deg behind at 0.5 Hz) turned the axis off
    # after each zero crossing of the force and cut the start of every half-period, a
    # 21.5 deg lag of what passed; the low-passed size stays above 3 N throughout
    from wmm_qp.estimation import Deadband

    rng = np.random.default_rng(1)
    db = Deadband(3.0, 0.2, 0.3)
    t = np.arange(0.0, 10.0, 0.01)
    f = np.zeros((t.size, 3))
    f[:, 0] = 10.0 * np.sin(2 * np.pi * 0.5 * t)
    f += rng.normal(0.0, 0.4, f.shape)
    out = np.array([db.apply(fk, 0.01) for fk in f])
    np.testing.assert_array_equal(out[100:, 0], f[100:, 0])  # passed whole after 1 s
    assert not out[:, 1:].any()  # the noise alone on y and z never passes
