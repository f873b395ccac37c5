"""The tick's fast paths give the very numbers of the straightforward code they replaced:
each test recomputes the plain formula here and compares bit for bit (or, where the
compiled code sums in another order, to 1e-12)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
from conftest import random_configuration

from wmm_qp.control.constraints import AccelerationTorqueLimit, JointPositionLimit
from wmm_qp.control.feae import Feae, FeaeConfig
from wmm_qp.control.objectives.feae import feae_at
from wmm_qp.testing import make

DT = 0.001


def _skew(x):
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


def test_lazy_static_torque_derivative_equals_the_eager_np_cross_formula(robot):
    ctrl = make("hqp", robot=robot, dt_s=DT)
    rng = np.random.default_rng(3)
    m, d = robot.pin_model, robot.pin_model.createData()
    jid = m.frames[robot.ee_frame_id].parentJoint
    for _ in range(20):
        q = random_configuration(robot, rng)
        f = rng.normal(0, 20, 3)
        c = ctrl.configuration_at(q, np.zeros(6), f)
        # the plain formula, in the order of calls the state makes them
        J = pin.computeFrameJacobian(m, d, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
        pin.computeGeneralizedGravity(m, d, q)
        p = d.oMf[robot.ee_frame_id].translation
        fext = [pin.Force.Zero() for _ in range(m.njoints)]
        fext[jid] = d.oMi[jid].actInv(pin.Force(f, np.cross(p, f)))
        dtau = pin.computeStaticTorqueDerivatives(m, d, q, fext)
        expected = (dtau - J[:3].T @ _skew(f) @ J[3:])[3:]
        # the world-force term is compiled (summed without BLAS's fused multiply-adds)
        scale = np.abs(expected).max()
        np.testing.assert_allclose(c.dtau_s_dq, expected, rtol=0, atol=1e-12 * scale)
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
    ctrl_off = make("wqp", robot=robot, feae={"enabled": False}, dt_s=DT)
    off, dq_n_off = feae_at(ctrl_off.configuration_at(q, np.zeros(6), np.zeros(3)), ctrl_off.feae)
    assert not off.grad_qm.any()  # not computed: dq_N is zero anyway
    assert np.isfinite(off.h)  # H is still there for the log
    assert not dq_n_off.any()
    ctrl_on = make("wqp", robot=robot, dt_s=DT)
    on, _ = feae_at(ctrl_on.configuration_at(q, np.zeros(6), np.zeros(3)), ctrl_on.feae)
    assert np.array_equal(on.grad_qm, Feae(robot, FeaeConfig()).evaluate(q).grad_qm)
    assert on.h == off.h


def _plain_active(b, dq, box_owner_names):
    """The active set with masks over the finite entries (tolerance 1e-7, relative)."""
    tol = 1e-7
    out = []
    fin_u, fin_l = np.isfinite(b.ub), np.isfinite(b.lb)
    ub = np.where(fin_u, b.ub, 0.0)
    lb = np.where(fin_l, b.lb, 0.0)
    for i in np.flatnonzero(fin_u & (dq >= ub - tol * np.maximum(1.0, np.abs(ub)))):
        out.append(box_owner_names[1][i] + "_upper")
    for i in np.flatnonzero(fin_l & (dq <= lb + tol * np.maximum(1.0, np.abs(lb)))):
        out.append(box_owner_names[0][i] + "_lower")
    slack = b.G @ dq - b.h
    for i in np.flatnonzero(slack >= -tol * np.maximum(1.0, np.abs(b.h))):
        out.append(b.row_names[i])
    return tuple(out)


def test_active_bounds_equal_the_masked_implementation_with_infinite_entries():
    from wmm_qp.control.stack import BoundSet

    rng = np.random.default_rng(5)
    n, m = 10, 12
    pos = tuple(f"p{i}" for i in range(n))
    speed = tuple(f"s{i}" for i in range(n))
    seen = 0
    for _ in range(300):
        ub_p, ub_s = rng.uniform(0, 2, n), rng.uniform(0, 2, n)
        lb_p, lb_s = -rng.uniform(0, 2, n), -rng.uniform(0, 2, n)
        for x in (ub_p, ub_s):
            x[rng.random(n) < 0.3] = np.inf
        for x in (lb_p, lb_s):
            x[rng.random(n) < 0.3] = -np.inf
        ub, lb = np.minimum(ub_p, ub_s), np.maximum(lb_p, lb_s)
        G = rng.normal(size=(m, n))
        dq = rng.uniform(-1, 1, n)
        h = G @ dq + rng.choice([0.0, 1e-9, 0.5, -1e-9], m)
        k = rng.integers(n)  # put an entry within the tolerance of its bound
        if np.isfinite(ub[k]):
            dq[k] = ub[k] - 1e-8
        boxes = ((pos, lb_p, ub_p), (speed, lb_s, ub_s))
        b = BoundSet(lb, ub, G, h, h, np.zeros(0, int), boxes, tuple(f"r{i}" for i in range(m)))
        # the owner of an entry: the later box where both are equally tight
        owners = (
            np.where(lb_s >= lb_p, np.array(speed), np.array(pos)),
            np.where(ub_s <= ub_p, np.array(speed), np.array(pos)),
        )
        new = b.active(dq)
        assert new == _plain_active(b, dq, owners)
        seen += len(new)
    assert seen > 300  # the cases do touch bounds


def test_position_bounds_on_whole_vectors_equal_the_masked_ones(robot):
    lim = JointPositionLimit(robot)
    rng = np.random.default_rng(6)
    up, lo = np.isfinite(robot.q_upper), np.isfinite(robot.q_lower)
    for _ in range(50):
        q = random_configuration(robot, rng) + rng.normal(0, 0.5, robot.nq)
        box = lim.compute(SimpleNamespace(q=q), DT)
        ub_old, lb_old = np.full(robot.nq, np.inf), np.full(robot.nq, -np.inf)
        ub_old[up] = np.maximum(0.0, lim.gain * (lim.q_hi[up] - q[up]) / DT)
        lb_old[lo] = np.minimum(0.0, lim.gain * (lim.q_lo[lo] - q[lo]) / DT)
        a = lim.ddq_max_rad_s2  # and at most the speed that brakes within ddq_max / 2
        d_hi, d_lo = np.maximum(lim.q_hi - q, 0.0), np.maximum(q - lim.q_lo, 0.0)
        ub_old[up] = np.minimum(ub_old[up], np.sqrt(a * d_hi)[up])
        lb_old[lo] = np.maximum(lb_old[lo], -np.sqrt(a * d_lo)[lo])
        assert np.array_equal(box.ub, ub_old) and np.array_equal(box.lb, lb_old)


def _plain_assembly(soft_boxes, G, h_raw, rate_boxes, Gr, hr, dq_prev, nb, hard=None):
    """The bound assembly in numpy, step by step (bounds.py's docstring); ``hard`` the
    actuators' box (lo, hi), which d_ref never leaves."""
    lb = np.max([b[0] for b in soft_boxes], axis=0)
    ub = np.min([b[1] for b in soft_boxes], axis=0)
    h = np.maximum(h_raw, 0.0)
    d = np.clip(dq_prev, lb, ub)

    def largest(g, room):
        room = np.maximum(room, 0.0)
        over = g > room
        return 1.0 if not over.any() else max(0.0, min(1.0, float(np.min(room[over] / g[over]))))

    base_only = ~G[:, nb:].any(axis=1)
    d[:nb] *= largest(G[base_only, :nb] @ d[:nb], h[base_only])
    d[nb:] *= largest(G[:, nb:] @ d[nb:], h - G[:, :nb] @ d[:nb])
    if hard is not None:
        d = np.clip(d, hard[0], hard[1])
        lb, ub = np.minimum(lb, d), np.maximum(ub, d)
    h = np.maximum(h, G @ d)
    for lo, hi in rate_boxes:
        lb, ub = np.minimum(np.maximum(lb, lo), d), np.maximum(np.minimum(ub, hi), d)
    return lb, ub, h, np.maximum(hr, Gr @ d), d


def test_compiled_bound_assembly_equals_the_numpy_steps(robot):
    from wmm_qp.control.stack.bounds import _assemble

    rng = np.random.default_rng(13)
    n, nb = robot.nq, robot.n_base
    for _ in range(200):
        soft = [(-rng.uniform(0, 2, n), rng.uniform(0, 2, n)) for _ in range(2)]
        G = rng.normal(size=(22, n))
        G[:8, nb:] = 0.0  # wheel rows: base columns only
        h_raw = rng.normal(0.5, 1.0, 22)
        rate = [(rng.normal(-0.5, 1, n), rng.normal(0.5, 1, n))]
        Gr, hr = rng.normal(size=(8, n)), rng.normal(0.0, 1.0, 8)
        dq_prev = rng.normal(0, 2, n)
        boxes = soft + rate
        # every other draw with an actuator box about dq_prev (the joints' acceleration)
        step = np.where(np.arange(n) < nb, np.inf, rng.uniform(0.01, 0.5, n))
        hard = (dq_prev - step, dq_prev + step) if rng.random() < 0.5 else None
        lo, hi = hard if hard is not None else (np.full(n, -np.inf), np.full(n, np.inf))
        got = _assemble(np.array([b[0] for b in boxes]), np.array([b[1] for b in boxes]),
                        len(soft), np.concatenate((G, Gr)), np.concatenate((h_raw, hr)), 22,
                        dq_prev, nb, True, lo, hi)  # fmt: skip
        lb, ub, h, h_rate, d = _plain_assembly(soft, G, h_raw, rate, Gr, hr, dq_prev, nb, hard)
        if hard is not None:  # the reachable previous command moved by at most the step
            assert np.all(np.abs(d - dq_prev)[nb:] <= step[nb:] + 1e-12)
        want = (lb, ub, np.concatenate((h, h_rate)), np.flatnonzero(h_raw < 0.0), d)
        for x, y in zip(got, want, strict=True):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)


def test_equal_norm_rows_keep_the_least_squares_objective_and_equalise_the_norms():
    from wmm_qp.control.qp.daqp_hierarchical import equal_norm_rows

    rng = np.random.default_rng(14)
    for m in (2, 3, 6, 10, 17):
        for _ in range(20):
            A = rng.normal(size=(m, 10)) * rng.uniform(0.01, 30, size=(m, 1))
            b = rng.normal(size=m)
            B, c = equal_norm_rows(A, b)
            norms = np.linalg.norm(B, axis=1)
            assert np.ptp(norms) <= 1e-12 * norms.max()
            for x in rng.normal(size=(5, 10)):
                assert abs(np.linalg.norm(A @ x - b) - np.linalg.norm(B @ x - c)) <= 1e-10 * (
                    1 + np.linalg.norm(A @ x - b)
                )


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
    every = make("hqp", robot=robot, feae={"gradient_every": 3}, dt_s=DT)
    each = make("hqp", robot=robot, dt_s=DT)
    rng = np.random.default_rng(10)
    q = robot.q0.copy()
    for k in range(9):
        q = q + rng.normal(0, 0.01, robot.nq)
        (va, a), (vb, b) = _feae(every, q), _feae(each, q)
        assert va.h == vb.h  # H is this tick's
        if k % 3 == 0:  # a computing tick: the very numbers of every-tick FEAE
            assert np.array_equal(a, b)
            held = a.copy()
        else:  # held from the last computing tick, not this q's
            assert np.array_equal(a, held)
            assert not np.array_equal(a, b)
    every.reset()
    assert np.array_equal(_feae(every, q)[1], _feae(each, q)[1])


def _feae(ctrl, q):
    """(FEAE's value, dq_N) at the controller's configuration at q."""
    return feae_at(ctrl.configuration_at(q, np.zeros(6), np.zeros(3)), ctrl.feae)


def _old_physics_step(plant) -> None:
    """The physics step written plainly: the base drive, the servo, saturation, friction,
    the force."""
    import mujoco

    from wmm_qp.robot import N_BASE, N_WHEELS

    d, dt = plant.data, plant.physics_dt_s
    step = plant._wheel_accel * dt
    plant._u_wheels += np.minimum(np.maximum(plant._u[:N_WHEELS] - plant._u_wheels, -step), step)
    theta = d.qpos[2]
    v_ref = plant.robot.base.P(float(theta)) @ plant._u_wheels
    v_ref = plant.robot.base.P(float(theta + 0.5 * dt * v_ref[2])) @ plant._u_wheels
    v_prev, e_b = plant._v_ref_prev, plant._e_int_b
    for axes, (kv, ki, lim, m) in ((slice(0, 2), plant._base_gains[0]),
                                   (slice(2, 3), plant._base_gains[1])):  # fmt: skip
        a = (v_ref[axes] - v_prev[axes]) / dt
        f = m * a + kv * (v_prev[axes] - d.qvel[axes]) + ki * e_b[axes]
        if np.linalg.norm(f) > lim:  # saturated: the force at the limit, undamped
            d.qfrc_applied[axes] = f * lim / np.linalg.norm(f)
            plant.model.dof_damping[axes] = 0.0
        else:
            e_b[axes] += dt * (v_prev[axes] - d.qvel[axes])
            d.qfrc_applied[axes] = m * a + kv * v_ref[axes] + ki * e_b[axes]
            plant.model.dof_damping[axes] = kv
    v_prev[:] = v_ref
    plant._q_ref += dt * plant._u[N_WHEELS:]
    q_m, dq_m = d.qpos[N_BASE:], d.qvel[N_BASE:]
    tau = plant.kp * (plant._q_ref - q_m) + plant.ki * plant._e_int
    tau = tau + plant.kd * (plant._u[N_WHEELS:] - dq_m) + plant.robot.gravity(q_m)
    sat = np.abs(tau) > plant.tau_lim_nm
    tau = np.clip(tau, -plant.tau_lim_nm, plant.tau_lim_nm)
    plant._tau[:] = tau
    plant._sat_tick |= sat
    plant._e_int += np.where(sat, 0.0, dt * (plant._q_ref - d.qpos[N_BASE:]))
    kd_implicit = np.where(sat, 0.0, plant.kd)
    plant.model.dof_damping[N_BASE:] = plant._fv + kd_implicit
    d.qfrc_applied[N_BASE:] = tau + kd_implicit * d.qvel[N_BASE:]
    fr, x = plant.friction, d.qvel[N_BASE:] / plant.friction.vs_rad_s
    plant.model.dof_frictionloss[N_BASE:] = fr.fc_nm + (fr.fs_nm - fr.fc_nm) * np.exp(-(x * x))
    f = np.zeros(3)
    for seg in plant.forces.segments:
        f += seg.force_at(plant.t_s)
    plant._f_ext[:] = f
    hid = plant._handle_id
    lever = d.xpos[hid] - d.xipos[hid]
    d.xfrc_applied[hid] = np.concatenate([f, np.cross(lever, f)])
    mujoco.mj_step(plant.model, plant.data)
    plant._steps += 1
    plant.t_s = plant._steps * dt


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
            (a._e_int_b, b._e_int_b),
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


def test_friction_with_kept_difference_equals_eq8_written_out():
    from wmm_qp.robot.friction import FrictionParams
    from wmm_qp.sim.config import PlantConfig

    fr = FrictionParams.from_config(PlantConfig())
    rng = np.random.default_rng(8)
    for sv in (0.0, 0.02):
        for p in (fr, fr.scaled(np.full((4, 7), 1.3))):
            for _ in range(50):
                dq = rng.normal(0, 0.3, 7) * (rng.random(7) < 0.8)
                sgn = np.tanh(dq / sv) if sv > 0 else np.sign(dq)
                x = dq / p.vs_rad_s
                plain = (
                    p.fc_nm + (p.fs_nm - p.fc_nm) * np.exp(-(x * x))
                ) * sgn + p.fv_nm_s_rad * dq
                assert p.torque_nm(dq, sv).tobytes() == plain.tobytes()


def test_arm_mass_in_one_take_equals_the_mirrored_crba_block(robot):
    from wmm_qp.robot.model import arm_mass

    m, d = robot.pin_model, robot.pin_model.createData()
    rng = np.random.default_rng(12)
    for _ in range(50):
        q = random_configuration(robot, rng)
        M_full = pin.crba(m, d, q)
        M = M_full[3:, 3:]
        assert arm_mass(M_full).tobytes() == (np.triu(M) + np.triu(M, 1).T).tobytes()


def test_acceleration_torque_box_equals_the_plain_formula_bit_for_bit(robot):
    # the plain numpy formula (the module docstring), the braking room included
    rng = np.random.default_rng(8)
    lim = np.asarray(robot.params.tau_lim_nm, dtype=float)
    for margin in (1.0, 0.8):
        c = AccelerationTorqueLimit(robot, AccelerationTorqueLimit.Options(margin=margin))
        for _ in range(50):
            tau = rng.normal(0.0, 0.7, 7) * lim  # some past s tau_lim, some past tau_lim
            dq_prev = rng.normal(0.0, 0.3, robot.nq)
            state = SimpleNamespace(dq=dq_prev, tau_servo_nm=tau)
            box = c.compute(state, DT)
            room = margin * lim
            a = np.abs(tau)
            if margin < 1.0:
                room = np.where(a >= room, a + 0.5 * np.maximum(lim - a, 0.0), room)
            lo = np.concatenate((np.full(3, -np.inf), dq_prev[3:] + (-room - tau) / c.k_v))
            hi = np.concatenate((np.full(3, np.inf), dq_prev[3:] + (room - tau) / c.k_v))
            assert np.array_equal(box.lb, lo) and np.array_equal(box.ub, hi)
