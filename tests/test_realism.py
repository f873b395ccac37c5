"""The controller's model is perturbed as configured; the plant's is not; eq. 8; configs."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from conftest import random_configuration

from wmm_qp.errors import TaskFileError
from wmm_qp.options import from_table
from wmm_qp.sim import FrictionParams, PlantConfig, RealismConfig
from wmm_qp.sim.realism import arm_bodies, perturbed_friction, perturbed_robot


def test_perturbed_model_masses_differ_by_mass_error_and_the_plants_do_not(robot):
    before = robot.mj_model.body_mass.copy()
    M_before = robot.mass_matrix(robot.q0[3:])
    est = perturbed_robot(robot, RealismConfig(mass_error=0.05))
    bodies = arm_bodies(robot.mj_model)
    ratio = est.mj_model.body_mass[bodies] / before[bodies]
    np.testing.assert_allclose(np.abs(ratio - 1.0), 0.05, rtol=1e-12)
    assert len(set(np.sign(ratio - 1.0))) == 2  # random signs, not all alike
    np.testing.assert_array_equal(robot.mj_model.body_mass, before)
    np.testing.assert_array_equal(robot.mass_matrix(robot.q0[3:]), M_before)
    assert np.max(np.abs(est.gravity(robot.q0[3:]) - robot.gravity(robot.q0[3:]))) > 0.1


def test_perturbed_pinocchio_and_mujoco_models_agree(robot):
    est = perturbed_robot(robot, RealismConfig(mass_error=0.2, com_error_m=0.01, seed=7))
    d = mujoco.MjData(est.mj_model)
    M = np.zeros((10, 10))
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = random_configuration(robot, rng)
        d.qpos[:] = q
        d.qvel[:] = 0.0
        mujoco.mj_forward(est.mj_model, d)
        mujoco.mj_fullM(est.mj_model, d, M)
        np.testing.assert_allclose(d.qfrc_bias[3:], est.gravity(q[3:]), atol=1e-9)
        np.testing.assert_allclose(M[3:, 3:], est.mass_matrix(q[3:]), atol=1e-9)


def test_zero_errors_give_the_true_model(robot):
    est = perturbed_robot(robot, RealismConfig(mass_error=0.0, com_error_m=0.0))
    q = robot.q0[3:]
    np.testing.assert_allclose(est.mass_matrix(q), robot.mass_matrix(q), atol=1e-12)
    np.testing.assert_allclose(est.gravity(q), robot.gravity(q), atol=1e-12)


def test_com_offsets_have_the_configured_length(robot):
    est = perturbed_robot(robot, RealismConfig(com_error_m=0.005))
    b = arm_bodies(robot.mj_model)
    shift = np.linalg.norm(est.mj_model.body_ipos[b] - robot.mj_model.body_ipos[b], axis=1)
    np.testing.assert_allclose(shift, 0.005, rtol=1e-9)


def test_the_seed_decides_the_draw(robot):
    g = [perturbed_robot(robot, RealismConfig(seed=s)).gravity(robot.q0[3:]) for s in (0, 0, 1)]
    np.testing.assert_array_equal(g[0], g[1])
    assert np.max(np.abs(g[0] - g[2])) > 1e-3


def test_perturbed_friction_parameters_are_off_by_friction_error():
    true = FrictionParams.from_config(PlantConfig())
    est = perturbed_friction(true, RealismConfig(friction_error=0.2))
    for a, b in ((est.fc_nm, true.fc_nm), (est.fv_nm_s_rad, true.fv_nm_s_rad)):
        np.testing.assert_allclose(np.abs(a / b - 1.0), 0.2, rtol=1e-12)


def test_friction_torque_is_eq8():
    p = FrictionParams(np.array([0.6]), np.array([0.9]), np.array([0.5]), np.array([0.02]))
    for dq in (1e-6, 0.02, -0.05, 0.5):
        expected = (0.6 + 0.3 * np.exp(-((dq / 0.02) ** 2))) * np.sign(dq) + 0.5 * dq
        assert p.torque_nm(np.array([dq]))[0] == pytest.approx(expected, rel=1e-12)
    assert p.torque_nm(np.array([0.0]))[0] == 0.0


def test_perfect_realism_turns_every_knob_off_and_keeps_the_seed():
    r = RealismConfig(seed=5).perfect()
    assert r.seed == 5
    knobs = {k: v for k, v in dataclasses.asdict(r).items() if k != "seed"}
    assert all(v == 0.0 for v in knobs.values())


def test_realism_defaults_are_on_and_no_gentler_than_the_issue():
    r = RealismConfig()
    assert r.mass_error >= 0.05 and r.com_error_m >= 0.005 and r.friction_error >= 0.2
    assert r.tau_noise_nm >= 0.1 and r.dq_noise_rad_s >= 0.005


def test_static_friction_below_coulomb_is_a_one_line_task_file_error():
    table = {"friction_fs_nm": [0.1] * 7}
    with pytest.raises(TaskFileError, match="plant.friction_fs_nm"):
        from_table(PlantConfig, table, path="t.toml", prefix="plant")
