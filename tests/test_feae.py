"""FEAE (eq. 22-30), the force ellipsoid and the eq. 3 reference."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import random_configuration

from wmm_qp.control.feae import Feae, FeaeConfig, force_ellipsoid
from wmm_qp.control.objectives import EndEffectorVelocity


@pytest.fixture(scope="module")
def feae(robot):
    return Feae(robot, FeaeConfig())


def test_h_at_q0_is_the_papers_value(robot, feae):
    # Kinova's published Gen3 parameters: 0.00981 on the bare arm; the paper reports 0.978e-2
    assert abs(feae.value(robot.q0) - 0.00981) < 5e-5


def test_counting_the_handle_adds_its_weight_to_tau_g(robot, feae):
    with_handle = Feae(robot, FeaeConfig(include_handle_weight=True))
    q = robot.q0
    extra = with_handle.evaluate(q).tau_g_nm - feae.evaluate(q).tau_g_nm
    np.testing.assert_allclose(with_handle.evaluate(q).tau_g_nm, robot.gravity(q[3:]))
    # the handle sits at the wrist: the wrist joints see little of it, joint 2 the most
    assert abs(extra[1]) == pytest.approx(np.max(np.abs(extra)))
    assert abs(extra[1]) > 5.0


def test_analytic_gradient_matches_central_finite_differences(robot, feae):
    rng = np.random.default_rng(3)
    eps = 1e-6
    for _ in range(8):
        q = random_configuration(robot, rng)
        grad = feae.evaluate(q).grad_qm
        fd = np.zeros(7)
        for k in range(7):
            e = np.zeros(robot.nq)
            e[3 + k] = eps
            fd[k] = (feae.value(q + e) - feae.value(q - e)) / (2 * eps)
        assert np.linalg.norm(grad - fd) <= 1e-6 * np.linalg.norm(fd)


def test_closed_form_second_derivatives_equal_pinocchios_kinematic_derivatives(robot):
    # the Gen3 is a serial chain of revolute joints: the closed form applies, and must
    # give what pinocchio's forward-kinematics derivatives give, for any (c, v)
    rng = np.random.default_rng(5)
    for cfg in (FeaeConfig(), FeaeConfig(include_handle_weight=True)):
        fast = Feae(robot, cfg)
        assert fast._closed_form
        for _ in range(6):
            q = random_configuration(robot, rng)
            fast.evaluate(q)  # sets the Jacobian the contractions read
            c, v = rng.normal(size=(3, 3)), rng.normal(size=(3, 7))
            ref = np.array(
                [fast._dj_contract_pinocchio(q, ci, vi) for ci, vi in zip(c, v, strict=True)]
            )
            np.testing.assert_allclose(fast._dj_contract_many(c, v), ref, rtol=1e-10, atol=1e-12)
        slow = Feae(robot, cfg)
        slow._closed_form = False  # the general path: the same gradient
        q = random_configuration(robot, rng)
        np.testing.assert_allclose(
            fast.evaluate(q).grad_qm, slow.evaluate(q).grad_qm, rtol=1e-10, atol=1e-14
        )


def test_null_space_velocity_is_eq30_on_the_arm_only(robot, feae):
    dq_n = feae.null_space_velocity(robot.q0)
    np.testing.assert_array_equal(dq_n[:3], 0.0)
    np.testing.assert_allclose(dq_n[3:], 5.0 * feae.evaluate(robot.q0).grad_qm)
    off = Feae(robot, FeaeConfig(enabled=False)).null_space_velocity(robot.q0)
    np.testing.assert_array_equal(off, 0.0)


def test_near_the_stretched_pose_dq_n_asks_the_bounded_rise_in_proportion_to_the_bend(robot, feae):
    cfg, speeds = feae.cfg, []
    for bend in (1e-2, 1e-3):  # joint 4: H ~ bend^-2, |grad H| ~ bend^-3 (a pole at 0)
        q = np.zeros(robot.nq)
        q[6] = bend
        value = feae.evaluate(q)
        dq_n = feae.step_velocity(value)
        room = cfg.rise_max_per_s * (cfg.w1 * value.h1 + cfg.w2 * value.h2)
        assert dq_n[3:] @ value.grad_qm == pytest.approx(room, rel=1e-9)
        assert cfg.k_N * np.linalg.norm(value.grad_qm) > 1e4 * np.linalg.norm(dq_n)
        speeds.append(np.linalg.norm(dq_n))
    assert speeds[1] == pytest.approx(0.1 * speeds[0], rel=0.05)


def test_gravity_projection_reproduces_tau_g_on_the_range_of_jm_transpose(robot, feae):
    q = robot.q0
    val = feae.evaluate(q)
    jm = robot.jacobian(q)[:3, 3:]
    # eq. 23 with f_e = -G_q (the force the EE exerts) leaves only the part of tau_g
    # outside range(J_m^T): the least-squares residual
    resid = val.tau_g_nm - jm.T @ val.g_q_n
    np.testing.assert_allclose(jm @ resid, 0.0, atol=1e-10)


def test_force_ellipsoid_radii_put_the_weighted_torque_on_the_unit_sphere(robot):
    q = robot.q0
    ell = force_ellipsoid(robot, q, include_gravity=False)
    jm = robot.jacobian(q)[:3, 3:]
    w = 1.0 / robot.params.tau_lim_nm
    for r, axis in zip(ell.radii_n, ell.axes_world.T, strict=True):
        assert np.linalg.norm(w * (jm.T @ (r * axis))) == pytest.approx(1.0)
    np.testing.assert_allclose(ell.axes_world.T @ ell.axes_world, np.eye(3), atol=1e-12)
    assert np.all(np.diff(ell.radii_n) >= 0)


def test_force_ellipsoid_centre_is_where_the_motors_carry_no_gravity(robot):
    q = robot.q0
    ell = force_ellipsoid(robot, q)
    jm = robot.jacobian(q)[:3, 3:]
    tau = jm.T @ ell.center_n + robot.gravity(q[3:])  # eq. 23 with f_e = centre
    assert np.linalg.norm(jm @ tau) < 1e-9


def test_the_end_effector_objective_forms_eq3_and_turns_back_to_the_held_orientation(robot):
    ref = EndEffectorVelocity(robot, EndEffectorVelocity.Options(K_x=10.0, K_rot=4.0))
    x0, R0 = robot.fk(robot.q0)
    ref.set_target(x0, R0, np.array([0.0, 0.01, 0.0]))
    q = robot.q0.copy()
    q[3] += 0.05
    q[9] += 0.1
    x, R = robot.fk(q)
    tw = ref.twist_at(x, R)
    np.testing.assert_allclose(tw[:3], np.array([0.0, 0.01, 0.0]) + 10.0 * (x0 - x))
    # a small step along w brings R closer to R0
    R_next = pin.exp3(tw[3:] * 0.01) @ R
    assert np.linalg.norm(pin.log3(R0 @ R_next.T)) < np.linalg.norm(pin.log3(R0 @ R.T))
