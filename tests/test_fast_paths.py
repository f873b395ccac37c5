"""The tick's fast paths (issue 7) give the very numbers of the straightforward code they
replace: each test recomputes the old formula and compares bit for bit (or, where the
old code is a different call order, to 1e-15 relative)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from conftest import random_configuration

from wmm_qp.control.constraints import JointPositionLimit
from wmm_qp.control.controllers import ControllerConfig, make_controller
from wmm_qp.control.controllers.base import Bounds
from wmm_qp.control.feae import Feae, FeaeConfig

DT = 0.001


def _skew(x):
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


def test_lazy_static_torque_derivative_equals_the_eager_np_cross_formula(robot):
    ctrl = make_controller(ControllerConfig(kind="hqp"), FeaeConfig(), robot, DT)
    c = ctrl.configuration
    rng = np.random.default_rng(3)
    m, d = robot.pin_model, robot.pin_model.createData()
    jid = m.frames[robot.ee_frame_id].parentJoint
    for _ in range(20):
        q = random_configuration(robot, rng)
        f = rng.normal(0, 20, 3)
        c.update(q, f)
        # the old _static_torque, in its order of calls
        J = pin.computeFrameJacobian(m, d, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
        pin.computeGeneralizedGravity(m, d, q)
        p = d.oMf[robot.ee_frame_id].translation
        fext = [pin.Force.Zero() for _ in range(m.njoints)]
        fext[jid] = d.oMi[jid].actInv(pin.Force(f, np.cross(p, f)))
        dtau = pin.computeStaticTorqueDerivatives(m, d, q, fext)
        expected = (dtau - J[:3].T @ _skew(f) @ J[3:])[3:]
        assert np.array_equal(c.dtau_s_dq, expected)
        assert np.array_equal(c.J, J)


def test_feae_given_the_configurations_jacobian_equals_its_own_evaluation(robot):
    rng = np.random.default_rng(4)
    for cfg in (FeaeConfig(), FeaeConfig(include_handle_weight=True)):
        a, b = Feae(robot, cfg), Feae(robot, cfg)
        for _ in range(20):
            q = random_configuration(robot, rng)
            J = robot.jacobian(q)
            va, vb = a.evaluate(q), b.evaluate(q, jacobian=J)
            assert (va.h, va.h1, va.h2) == (vb.h, vb.h1, vb.h2)
            assert np.array_equal(va.grad_qm, vb.grad_qm)
            assert np.array_equal(va.g_q_n, vb.g_q_n)


def test_feae_gradient_is_skipped_only_where_nothing_reads_it(robot):
    q = robot.q0
    off = make_controller(ControllerConfig(kind="wqp"), FeaeConfig(enabled=False), robot, DT)
    off.configuration.update(q, np.zeros(3))
    assert not off.configuration.feae.grad_qm.any()  # not computed: dq_N is zero anyway
    assert np.isfinite(off.configuration.feae.h)  # H is still there for the log
    assert not off.configuration.dq_n.any()
    on = make_controller(ControllerConfig(kind="wqp"), FeaeConfig(), robot, DT)
    on.configuration.update(q, np.zeros(3))
    assert np.array_equal(
        on.configuration.feae.grad_qm, Feae(robot, FeaeConfig()).evaluate(q).grad_qm
    )
    assert on.configuration.feae.h == off.configuration.feae.h


def _old_active(b: Bounds, dq, pos_names, speed_names):
    tol = 1e-7
    out = []
    fin_u, fin_l = np.isfinite(b.ub), np.isfinite(b.lb)
    ub = np.where(fin_u, b.ub, 0.0)
    lb = np.where(fin_l, b.lb, 0.0)
    for i in np.flatnonzero(fin_u & (dq >= ub - tol * np.maximum(1.0, np.abs(ub)))):
        out.append((pos_names if b.box_from_position[i] else speed_names)[i] + "_upper")
    for i in np.flatnonzero(fin_l & (dq <= lb + tol * np.maximum(1.0, np.abs(lb)))):
        out.append((pos_names if b.box_from_position[i] else speed_names)[i] + "_lower")
    slack = b.G @ dq - b.h
    for i in np.flatnonzero(slack >= -tol * np.maximum(1.0, np.abs(b.h))):
        out.append(b.row_names[i])
    return tuple(out)


def test_active_bounds_equal_the_masked_implementation_with_infinite_entries():
    rng = np.random.default_rng(5)
    n, m = 10, 12
    pos = [f"p{i}" for i in range(n)]
    speed = [f"s{i}" for i in range(n)]
    seen = 0
    for _ in range(300):
        ub = rng.uniform(0, 2, n)
        lb = -rng.uniform(0, 2, n)
        ub[rng.random(n) < 0.3] = np.inf
        lb[rng.random(n) < 0.3] = -np.inf
        G = rng.normal(size=(m, n))
        dq = rng.uniform(-1, 1, n)
        h = G @ dq + rng.choice([0.0, 1e-9, 0.5, -1e-9], m)
        # put some entries exactly on or within the tolerance of their bounds
        k = rng.integers(n)
        if np.isfinite(ub[k]):
            dq[k] = ub[k] - 1e-8
        b = Bounds(lb, ub, G, h, h, rng.random(n) < 0.5, [f"r{i}" for i in range(m)],
                   slice(0, 0), np.zeros(0, dtype=int))  # fmt: skip
        new = b.active(dq, b.row_names, pos, speed)
        assert new == _old_active(b, dq, pos, speed)
        seen += len(new)
    assert seen > 300  # the cases do touch bounds


def test_position_bounds_on_whole_vectors_equal_the_masked_ones(robot):
    lim = JointPositionLimit(robot, 0.08, 0.5)
    rng = np.random.default_rng(6)

    class C:
        q_now = None

    for _ in range(50):
        C.q_now = random_configuration(robot, rng) + rng.normal(0, 0.5, robot.nq)
        lb, ub = (x.copy() for x in lim.compute_bounds(C, DT))
        up, lo = lim.finite_upper, lim.finite_lower
        ub_old, lb_old = np.full(robot.nq, np.inf), np.full(robot.nq, -np.inf)
        ub_old[up] = np.maximum(0.0, lim.gain * (lim.q_hi[up] - C.q_now[up]) / DT)
        lb_old[lo] = np.minimum(0.0, lim.gain * (lim.q_lo[lo] - C.q_now[lo]) / DT)
        assert np.array_equal(ub, ub_old) and np.array_equal(lb, lb_old)


def test_wheel_speeds_and_matrix_kept_per_heading_equal_the_base_formulas(robot):
    rng = np.random.default_rng(7)
    J_B_pinv = np.linalg.pinv(robot.base.J_B)
    for _ in range(30):
        q = random_configuration(robot, rng)
        dq = rng.normal(0, 1, robot.nq)
        for _ in range(2):  # the second call hits the kept heading
            u = robot.joint_to_wheel_velocity(dq, q)
            old = np.concatenate([robot.base.wheel_speeds(dq[:3], float(q[2])), dq[3:]])
            assert np.array_equal(u, old)
            B = robot.wheel_matrix(q[2])
            assert np.array_equal(B, J_B_pinv @ robot.base.J_I(float(q[2])).T)


def _old_daqp_solve(problem):
    import daqp

    big, n = 1e30, problem.n
    rows, upper, lower, sense = [], [], [], []
    lb = np.full(n, -big) if problem.lb is None else np.maximum(problem.lb, -big)
    ub = np.full(n, big) if problem.ub is None else np.minimum(problem.ub, big)
    if problem.G is not None:
        rows.append(problem.G)
        upper.append(np.minimum(problem.h, big))
        lower.append(np.full(problem.G.shape[0], -big))
        sense.append(np.zeros(problem.G.shape[0], dtype=np.int32))
    if problem.A is not None:
        rows.append(problem.A)
        upper.append(problem.b)
        lower.append(problem.b)
        sense.append(np.full(problem.A.shape[0], 5, dtype=np.int32))
    A = np.vstack(rows) if rows else np.zeros((0, n))
    bu, bl = np.concatenate([ub, *upper]), np.concatenate([lb, *lower])
    s = np.concatenate([np.zeros(n, dtype=np.int32), *sense])
    x, _, flag, _ = daqp.solve(problem.P, problem.c, A, bu, bl, s, rho_soft=1e-9)
    return np.array(x), flag


def test_daqp_single_qp_from_kept_arrays_equals_the_stacked_call():
    from wmm_qp.control.qp import QpProblem, make_backend

    backend = make_backend("daqp-hier")
    rng = np.random.default_rng(9)
    solved = 0
    for k in range(120):
        n = 10
        M = rng.normal(size=(n, n))
        P = M @ M.T + 0.1 * np.eye(n)
        c = rng.normal(size=n)
        G = rng.normal(size=(rng.integers(0, 12), n)) if k % 3 else None
        h = None if G is None else rng.uniform(0, 1, G.shape[0])
        A = rng.normal(size=(2, n)) if k % 4 == 0 else None
        b = None if A is None else rng.normal(size=2) * 0.1
        lb = -rng.uniform(0.5, 2, n) if k % 5 else None
        ub = rng.uniform(0.5, 2, n) if k % 5 else None
        if lb is not None:
            lb[rng.random(n) < 0.2] = -np.inf
        problem = QpProblem(P, c, G, h, A, b, lb, ub)
        x_old, flag = _old_daqp_solve(problem)
        if flag not in (1, 2):
            continue
        assert np.array_equal(backend.solve(problem), x_old)
        solved += 1
    assert solved > 60


def test_feae_gradient_every_n_ticks_holds_dq_n_between_and_keeps_h_current(robot):
    every = make_controller(
        ControllerConfig(kind="hqp"), FeaeConfig(gradient_every=3), robot, DT
    ).configuration
    each = make_controller(ControllerConfig(kind="hqp"), FeaeConfig(), robot, DT).configuration
    rng = np.random.default_rng(10)
    q = robot.q0.copy()
    for k in range(9):
        q = q + rng.normal(0, 0.01, robot.nq)
        every.update(q, np.zeros(3))
        each.update(q, np.zeros(3))
        assert every.feae.h == each.feae.h  # H is this tick's
        if k % 3 == 0:  # a computing tick: the very numbers of every-tick FEAE
            assert np.array_equal(every.dq_n, each.dq_n)
            held = every.dq_n.copy()
        else:  # held from the last computing tick, not this q's
            assert np.array_equal(every.dq_n, held)
            assert not np.array_equal(every.dq_n, each.dq_n)
    every.forget_feae_gradient()
    every.update(q, np.zeros(3))
    assert np.array_equal(every.dq_n, each.dq_n)


def test_deadband_of_a_3_vector_equals_np_where_including_signed_zeros_and_nan():
    from wmm_qp.estimation.base import deadband

    rng = np.random.default_rng(12)
    cases = [rng.normal(0, 1, 3) for _ in range(200)]
    cases += [np.array([-0.0, 0.0, np.nan]), np.array([0.5, -0.5, 0.49999999])]
    for f in cases:
        expected = np.where(np.abs(f) < 0.5, 0.0, f)
        got = deadband(f, 0.5)
        assert np.array_equal(got, expected, equal_nan=True)
        assert np.array_equal(np.signbit(got), np.signbit(expected))


def _old_physics_step(plant) -> None:
    """MujocoPlant._physics_step as it was before the fused version (commit 420a2a4)."""
    import mujoco

    from wmm_qp.robot import N_BASE, N_WHEELS

    d, dt = plant.data, plant.physics_dt_s
    step = plant._wheel_accel * dt
    plant._u_wheels += np.minimum(np.maximum(plant._u[:N_WHEELS] - plant._u_wheels, -step), step)
    theta = d.qpos[2]
    dq_b = plant.robot.base.P(float(theta)) @ plant._u_wheels
    dq_b = plant.robot.base.P(float(theta + 0.5 * dt * dq_b[2])) @ plant._u_wheels
    q_b_next = d.qpos[:N_BASE] + dt * dq_b
    d.qvel[:N_BASE] = dq_b
    plant._q_ref += dt * plant._u[N_WHEELS:]
    tau, sat = plant._servo_torque()
    plant._tau[:] = tau
    plant._sat_tick |= sat
    plant._e_int += np.where(sat, 0.0, dt * (plant._q_ref - d.qpos[N_BASE:]))
    kd_implicit = np.where(sat, 0.0, plant.kd)
    plant.model.dof_damping[N_BASE:] = plant._fv + kd_implicit
    d.qfrc_applied[N_BASE:] = tau + kd_implicit * d.qvel[N_BASE:]
    d.qfrc_applied[:N_BASE] = 0.0
    plant.model.dof_frictionloss[N_BASE:] = plant.friction.magnitude_nm(d.qvel[N_BASE:])
    f = np.zeros(3)
    for seg in plant.forces.segments:
        f += seg.force_at(plant.t_s)
    plant._f_ext[:] = f
    hid = plant._handle_id
    lever = d.xpos[hid] - d.xipos[hid]
    d.xfrc_applied[hid] = np.concatenate([f, np.cross(lever, f)])
    mujoco.mj_step(plant.model, plant.data)
    d.qpos[:N_BASE] = q_b_next
    d.qvel[:N_BASE] = plant.robot.base.P(float(q_b_next[2])) @ plant._u_wheels
    plant.t_s += dt


def test_fused_physics_step_equals_the_old_step_through_saturation_and_forces(robot):
    from wmm_qp.sim import MujocoPlant
    from wmm_qp.sim.forces import ForceSchedule, ForceSegment

    forces = ForceSchedule(
        [
            ForceSegment(0.05, 0.25, (10.0, -5.0, -30.0), ramp_s=0.05),
            ForceSegment(0.1, 0.3, (0.0, 3.0, -8.0), kind="payload", shape="bump"),
        ]
    )
    q0 = robot.params.configurations["q0"]
    a, b = (MujocoPlant(robot, q0, forces=forces, control_dt_s=DT) for _ in range(2))
    rng = np.random.default_rng(5)
    saturated = 0
    for k in range(300):
        u = np.concatenate([rng.normal(0, 3, 4), rng.normal(0, 0.3 if k < 200 else 4.0, 7)])
        a.command(u)
        b.command(u)
        a._sat_tick[:] = False
        a._physics_step()
        b._sat_tick[:] = False
        _old_physics_step(b)
        saturated += int(a._sat_tick.any())
        for x, y in (
            (a.data.qpos, b.data.qpos),
            (a.data.qvel, b.data.qvel),
            (a._tau, b._tau),
            (a._e_int, b._e_int),
            (a._sat_tick, b._sat_tick),
            (a.model.dof_damping, b.model.dof_damping),
            (a.model.dof_frictionloss, b.model.dof_frictionloss),
            (a.data.xfrc_applied, b.data.xfrc_applied),
            (a.data.qfrc_applied, b.data.qfrc_applied),
        ):
            assert x.tobytes() == y.tobytes(), k
    assert saturated > 0  # the masked (saturated) branch ran too


def test_force_schedule_skipping_zero_profiles_equals_the_sum_of_all_segments():
    from wmm_qp.sim.forces import ForceSchedule, ForceSegment

    sched = ForceSchedule(
        [
            ForceSegment(0.5, 2.0, (-0.0, 4.0, -30.0), ramp_s=0.2),
            ForceSegment(1.0, 3.0, (1.5, -0.0, 0.0), kind="payload", shape="bump"),
            ForceSegment(2.5, 4.0, (0.0, 0.0, -0.0), ramp_s=0.0),
        ]
    )
    for t in np.linspace(0.0, 4.5, 901):
        for kind in (None, "user", "payload"):
            f = np.zeros(3)
            for seg in sched.segments:
                if kind is None or seg.kind == kind:
                    f += seg.force_at(t)
            assert sched.force_at(t, kind).tobytes() == f.tobytes()


def test_observer_friction_with_kept_difference_equals_friction_params_torque(robot):
    from wmm_qp.estimation import ObserverConfig, make_observer
    from wmm_qp.robot.friction import FrictionParams
    from wmm_qp.sim.config import PlantConfig

    fr = FrictionParams.from_config(PlantConfig())
    rng = np.random.default_rng(8)
    for sv in (0.0, 0.02):
        obs = make_observer(
            ObserverConfig(friction_sign_velocity_rad_s=sv), robot, DT, friction_params_est=fr
        )
        for _ in range(50):
            dq = rng.normal(0, 0.3, 7) * (rng.random(7) < 0.8)
            assert obs._friction(dq).tobytes() == fr.torque_nm(dq, sv).tobytes()
        other = fr.scaled(np.full((4, 7), 1.3))  # a new parameter set is picked up
        obs.friction = other
        assert obs._friction(dq).tobytes() == other.torque_nm(dq, sv).tobytes()


def test_arm_mass_in_one_take_equals_mirror_upper_of_crba(robot):
    from wmm_qp.estimation.base import arm_mass_from_crba, mirror_upper

    m, d = robot.pin_model, robot.pin_model.createData()
    rng = np.random.default_rng(12)
    for _ in range(50):
        q = random_configuration(robot, rng)
        M_full = pin.crba(m, d, q)
        new = arm_mass_from_crba(M_full)
        old = mirror_upper(M_full.copy()[3:, 3:])
        assert new.tobytes() == old.tobytes()
        assert np.array_equal(new, new.T)
