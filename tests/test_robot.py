"""The robot model: forward kinematics, Jacobians, arm dynamics, MuJoCo vs pinocchio."""

from __future__ import annotations

import shutil
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from conftest import random_configuration

from wmm_qp.apps.cli import main
from wmm_qp.errors import RobotFileError
from wmm_qp.robot import DEFAULT_ROBOT, RobotModel

PAPER_X0_M = np.array([0.65, -0.0246, 0.4921])  # paper sec. 4.1


def test_end_effector_at_q0_is_the_papers_x0_within_1mm(robot):
    p, _ = robot.fk(robot.q0)
    assert np.max(np.abs(p - PAPER_X0_M)) < 1e-3


def _fd_twist(robot, q, i, h=1e-6):
    qp, qm = q.copy(), q.copy()
    qp[i] += h
    qm[i] -= h
    pp, Rp = robot.fk(qp)
    pm, Rm = robot.fk(qm)
    v = (pp - pm) / (2 * h)
    w = pin.log3(Rp @ Rm.T) / (2 * h)  # world-frame angular velocity
    return np.concatenate([v, w])


def test_generalized_jacobian_matches_finite_differences_of_fk(robot):
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = random_configuration(robot, rng)
        J = robot.jacobian(q)
        J_fd = np.column_stack([_fd_twist(robot, q, i) for i in range(robot.nq)])
        np.testing.assert_allclose(J, J_fd, atol=1e-6)


def test_wheel_jacobian_matches_finite_differences_through_the_base(robot):
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(10):
        q = random_configuration(robot, rng)
        J_u = robot.wheel_jacobian(q)
        assert J_u.shape == (6, 11)
        cols = []
        for k in range(11):
            u = np.zeros(11)
            u[k] = 1.0
            dq = robot.wheel_to_joint_velocity(u, q)
            pp, Rp = robot.fk(q + h * dq)
            pm, Rm = robot.fk(q - h * dq)
            cols.append(np.concatenate([(pp - pm) / (2 * h), pin.log3(Rp @ Rm.T) / (2 * h)]))
        np.testing.assert_allclose(J_u, np.column_stack(cols), atol=1e-6)


def test_base_constraint_matrix_is_eq31_at_several_headings(robot):
    Rw, l1, l2 = 0.076, 0.25, 0.22
    k = 1.0 / (l1 + l2)
    J_B = Rw / 4 * np.array([[1, 1, 1, 1], [-1, 1, 1, -1], [-k, k, -k, k]])
    for theta in (0.0, 0.3, np.pi / 2, -2.0, np.pi):
        J_I = np.array(
            [[np.cos(theta), -np.sin(theta), 0], [np.sin(theta), np.cos(theta), 0], [0, 0, 1]]
        )
        q = robot.q0.copy()
        q[2] = theta
        np.testing.assert_allclose(robot.base_constraint(q), J_I @ J_B, atol=1e-15)


def test_arm_jacobian_is_the_arm_columns_and_mujoco_agrees(robot):
    m = robot.mj_model
    d = mujoco.MjData(m)
    body = m.body(robot.params.ee_frame).id
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = random_configuration(robot, rng)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        jacp = np.zeros((3, m.nv))
        jacr = np.zeros((3, m.nv))
        mujoco.mj_jacBody(m, d, jacp, jacr, body)
        J_mj = np.vstack([jacp, jacr])
        np.testing.assert_allclose(robot.arm_jacobian(q), J_mj[:, 3:], atol=1e-9)
        np.testing.assert_allclose(robot.jacobian(q), J_mj, atol=1e-9)


def test_mujoco_and_pinocchio_agree_on_mass_matrix_gravity_and_coriolis(robot):
    m = robot.mj_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(4)
    for _ in range(10):
        q = random_configuration(robot, rng)
        dq_m = rng.normal(size=7)
        d.qpos[:] = q
        d.qvel[:] = 0.0
        d.qvel[3:] = dq_m
        mujoco.mj_forward(m, d)
        M_full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M_full)
        np.testing.assert_allclose(robot.mass_matrix(q[3:]), M_full[3:, 3:], atol=1e-9)
        # qfrc_bias = C dq + g; with dq = 0 it is g
        bias_moving = d.qfrc_bias[3:].copy()
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        g = d.qfrc_bias[3:].copy()
        np.testing.assert_allclose(robot.gravity(q[3:]), g, atol=1e-9)
        np.testing.assert_allclose(robot.coriolis_times_dq(q[3:], dq_m), bias_moving - g, atol=1e-9)
        C = robot.coriolis_matrix(q[3:], dq_m)
        np.testing.assert_allclose(C @ dq_m, bias_moving - g, atol=1e-9)


def test_joint2_gravity_torque_with_the_handle_at_q0_is_26nm(robot):
    tau_g = robot.gravity(robot.q0[3:])
    assert abs(abs(tau_g[1]) - 26.0) <= 1.0
    # the bare arm (Kinova's published parameters) carries 14.47 Nm: the handle adds the rest
    assert robot.handle_mass_kg() > 1.0


def test_missing_robot_file_gets_a_one_line_error_naming_it(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(RobotFileError) as info:
        RobotModel(missing)
    assert str(missing) in str(info.value) and "\n" not in str(info.value)


def test_broken_mjcf_gets_a_one_line_error_naming_the_model_file(tmp_path):
    robots = Path(DEFAULT_ROBOT).parent
    shutil.copy(DEFAULT_ROBOT, tmp_path / "r.toml")
    text = (robots / "wmm_gen3.xml").read_text()
    (tmp_path / "wmm_gen3.xml").write_text(text.replace("</worldbody>", ""))
    with pytest.raises(RobotFileError) as info:
        RobotModel(tmp_path / "r.toml")
    msg = str(info.value)
    assert str(tmp_path / "wmm_gen3.xml") in msg and "\n" not in msg


def test_robot_parameter_file_with_a_wrong_length_is_refused(tmp_path):
    robots = Path(DEFAULT_ROBOT).parent
    shutil.copy(robots / "wmm_gen3.xml", tmp_path / "wmm_gen3.xml")
    text = Path(DEFAULT_ROBOT).read_text()
    (tmp_path / "r.toml").write_text(text.replace("w_tau = [1.0, ", "w_tau = ["))
    with pytest.raises(RobotFileError, match="w_tau"):
        RobotModel(tmp_path / "r.toml")


def test_cli_kinematics_reports_x0_and_refuses_a_missing_robot(capsys, tmp_path):
    import json

    assert main(["kinematics", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.max(np.abs(np.array(out["ee_position_world_m"]) - PAPER_X0_M)) < 1e-3
    assert main(["kinematics", "--robot", str(tmp_path / "x.toml")]) == 2
    err = capsys.readouterr().err
    assert "x.toml" in err and err.count("\n") == 1


def test_kinematics_cache_returns_bit_identical_fresh_copies(robot):
    # the model keeps the last configuration's fk and Jacobian (a tick asks several times)
    rng = np.random.default_rng(7)
    data = robot.pin_model.createData()
    qs = [random_configuration(robot, rng) for _ in range(4)]
    for q in qs + qs[::-1] + qs:
        p, R = robot.fk(q)
        J = robot.jacobian(q)
        pin.forwardKinematics(robot.pin_model, data, q)
        pin.updateFramePlacement(robot.pin_model, data, robot.ee_frame_id)
        np.testing.assert_array_equal(p, data.oMf[robot.ee_frame_id].translation)
        np.testing.assert_array_equal(R, data.oMf[robot.ee_frame_id].rotation)
        J_fresh = pin.computeFrameJacobian(
            robot.pin_model, data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        np.testing.assert_array_equal(J, J_fresh)
        p[:] = 0.0  # the caller owns what it got: the next hit is unchanged
        J[:] = 0.0
        assert np.any(robot.fk(q)[0] != 0.0) and np.any(robot.jacobian(q) != 0.0)


def test_a_shallow_copy_with_its_own_model_does_not_share_the_kinematics_cache(robot):
    import copy

    q = robot.q0.copy()
    p_robot, _ = robot.fk(q)
    est = copy.copy(robot)  # what plant.realism.perturbed_robot starts from
    est.pin_model = pin.Model(robot.pin_model)
    est.pin_model.jointPlacements[1] = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.5]))
    est.pin_data = est.pin_model.createData()
    p_est, _ = est.fk(q)
    np.testing.assert_allclose(p_est - p_robot, [0.0, 0.0, 0.5], atol=1e-12)
    np.testing.assert_array_equal(robot.fk(q)[0], p_robot)


def test_fk_after_a_jacobian_at_the_same_q_is_bit_identical_to_plain_fk(robot):
    rng = np.random.default_rng(8)
    data = robot.pin_model.createData()
    for _ in range(20):
        q = random_configuration(robot, rng)
        robot.jacobian(q)  # fills the fk cache from the Jacobian's forward pass
        p, R = robot.fk(q)
        pin.forwardKinematics(robot.pin_model, data, q)
        pin.updateFramePlacement(robot.pin_model, data, robot.ee_frame_id)
        assert p.tobytes() == data.oMf[robot.ee_frame_id].translation.tobytes()
        assert R.tobytes() == data.oMf[robot.ee_frame_id].rotation.tobytes()


def test_mass_matrix_is_the_symmetrised_crba_block_to_the_bit(robot):
    rng = np.random.default_rng(9)
    data = robot.pin_model.createData()
    for _ in range(20):
        q = random_configuration(robot, rng)
        M = pin.crba(robot.pin_model, data, np.concatenate([np.zeros(3), q[3:]]))
        expected = (np.triu(M) + np.triu(M, 1).T)[3:, 3:]
        assert robot.mass_matrix(q[3:]).tobytes() == expected.tobytes()
