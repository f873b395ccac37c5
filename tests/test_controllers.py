"""pinv (eq. 2), hqp and wqp: equal when no bound is active, bounds held when one is."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from wmm_qp.control import ControllerConfig, make_controller
from wmm_qp.control.feae import FeaeConfig
from wmm_qp.errors import UnknownChoiceError
from wmm_qp.status import STATUS_NAMES
from wmm_qp.testing import make

DT = 0.01


def _ctrl(robot, kind, **kw):
    return make(kind, robot=robot, dt_s=DT, **kw)


def _state(ctrl, q, f=(0.0, 0.0, 0.0), dq_prev=None):
    """The controller's tick state at q with the force f (and a previous command)."""
    state = ctrl.configuration_at(np.asarray(q, float), np.zeros(6), np.asarray(f, float))
    return state if dq_prev is None else state.with_velocity(dq_prev, None)


def _objective(ctrl, name):
    return next(o for level in ctrl.stack.levels for o in level if o.name == name)


def _headroom_rows(ctrl, q, f=(0.0, 0.0, 0.0)):
    return _objective(ctrl, "torque_headroom").rows(_state(ctrl, q, f))


@pytest.fixture(scope="module")
def trio(robot):
    return {k: _ctrl(robot, k, solver="daqp") for k in ("pinv", "hqp", "wqp")}


def _inside_q(robot, draw):
    """A configuration well inside the joint limits (no position bound near)."""
    q = np.zeros(robot.nq)
    for i in range(robot.nq):
        lo, hi = robot.q_lower[i], robot.q_upper[i]
        lo = -np.pi if not np.isfinite(lo) else lo + 0.4
        hi = np.pi if not np.isfinite(hi) else hi - 0.4
        q[i] = draw(st.floats(lo, hi))
    return q


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.data())
def test_strict_qp_equals_pseudoinverse_when_no_bound_is_active(robot, trio, data):
    q = _inside_q(robot, data.draw)
    # eq. 2 is itself ill-posed near a singularity: keep J well conditioned
    assume(np.linalg.svd(robot.jacobian(q), compute_uv=False)[-1] > 0.05)
    dx_r = np.array([data.draw(st.floats(-0.05, 0.05)) for _ in range(6)])
    # steady motion: both already move at eq. 2's command (the acceleration bounds, on
    # the arm's torque and the wheels, are not active)
    trio["pinv"].reset()
    probe = trio["pinv"].step(q, dx_r, np.zeros(3))
    trio["pinv"].reset(probe.dq)
    pinv = trio["pinv"].step(q, dx_r, np.zeros(3))
    if pinv.status != "ok":  # eq. 2 breaks a bound here: not this property's case
        return
    b = pinv.bounds
    slack = min(np.min(b.ub - pinv.dq), np.min(pinv.dq - b.lb), np.min(b.h - b.G @ pinv.dq))
    if slack < 1e-6:  # eq. 2 is on a bound (e.g. a static torque past the acceleration-
        return  # torque margin pins the box at the previous command): a bound is active
    hqp_ctrl = trio["hqp"]
    if _headroom_rows(hqp_ctrl, q)[0].shape[0]:
        return  # a joint near its torque bound: the headroom task is active, not this case
    hqp_ctrl.reset(probe.dq)
    hqp = hqp_ctrl.step(q, dx_r, np.zeros(3))
    assert hqp.status == "ok"
    np.testing.assert_allclose(hqp.dq, pinv.dq, atol=1e-6)


def test_weighted_qp_is_close_to_strict_without_bounds(robot, trio):
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(30):
        q = robot.q0 + rng.normal(0, 0.2, robot.nq)
        dx_r = rng.uniform(-0.05, 0.05, 6)
        # steady motion: both already move at eq. 2's command (no acceleration torque)
        probe = trio["pinv"].step(q, dx_r, np.zeros(3))
        trio["pinv"].reset(probe.dq)
        if _headroom_rows(trio["wqp"], q)[0].shape[0]:
            continue  # a joint near its torque bound: the headroom term is on, not this case
        trio["wqp"].reset(probe.dq)
        pinv = trio["pinv"].step(q, dx_r, np.zeros(3))
        wqp = trio["wqp"].step(q, dx_r, np.zeros(3))
        if pinv.status != "ok":  # a bound (e.g. the acceleration torque) is active
            continue
        checked += 1
        assert wqp.primary_residual < 1e-2 * np.linalg.norm(dx_r)
        assert np.linalg.norm(wqp.dq - pinv.dq) < 1e-2 * np.linalg.norm(pinv.dq)
    assert checked >= 5


def test_controller_output_is_eq2_by_hand_at_q0(robot, trio):
    dx_r = np.array([0.01, -0.02, 0.0, 0.0, 0.05, 0.0])
    out = trio["pinv"].step(robot.q0, dx_r, np.zeros(3))
    J = robot.jacobian(robot.q0)
    dq_n = trio["pinv"].feae.feae.null_space_velocity(robot.q0)
    Jp = np.linalg.pinv(J)
    np.testing.assert_allclose(out.dq, Jp @ dx_r + (np.eye(10) - Jp @ J) @ dq_n, atol=1e-12)
    np.testing.assert_allclose(out.u, robot.joint_to_wheel_velocity(out.dq, robot.q0))
    assert out.u.shape == (11,) and out.status in STATUS_NAMES


def test_joint_near_its_limit_qp_stays_inside_while_pinv_crosses(robot):
    q = robot.q0.copy()
    q[6] = robot.q_upper[6] - 0.004  # joint_4, 2.566 rad
    e4 = np.zeros(robot.nq)
    e4[6] = 2.0
    dx_r = robot.jacobian(q) @ e4  # the twist of joint 4 turning up at 2 rad/s
    pinv = _ctrl(robot, "pinv").step(q, dx_r, np.zeros(3))
    assert q[6] + pinv.dq[6] * DT > robot.q_upper[6]
    for kind in ("hqp", "wqp"):
        out = _ctrl(robot, kind).step(q, dx_r, np.zeros(3))
        assert q[6] + out.dq[6] * DT <= robot.q_upper[6]
        assert out.dq[6] <= 1e-9  # inside the margin band: no further up
        assert "joint_4_position_upper" in out.active_bounds


def test_speed_caps_hold_for_qp_while_pinv_exceeds_them(robot):
    q = robot.q0.copy()
    dx_r = np.array([1.5, 1.0, -0.8, 0.0, 1.0, 0.5])
    w_max = robot.params.wheel_speed_max_rad_s
    dq_max = robot.params.dq_max_rad_s
    pinv = _ctrl(robot, "pinv").step(q, dx_r, np.zeros(3))
    assert np.any(np.abs(pinv.u[4:]) > dq_max) or np.any(np.abs(pinv.u[:4]) > w_max)
    for kind in ("hqp", "wqp"):
        out = _ctrl(robot, kind).step(q, dx_r, np.zeros(3))
        assert np.all(np.abs(out.u[:4]) <= w_max + 1e-6)
        assert np.all(np.abs(out.u[4:]) <= dq_max + 1e-6)
        assert out.status == "primary_stuck"
        assert np.all(np.isfinite(out.u))


def test_wheel_speed_change_per_tick_holds_for_qp_while_pinv_exceeds_it(robot):
    q = robot.q0.copy()
    step = robot.params.wheel_accel_max_rad_s2 * DT  # rad/s per tick
    dx_r = np.array([0.3, 0.2, 0.0, 0.0, 0.0, 0.0])  # the handle off at 0.36 m/s from rest
    pinv = _ctrl(robot, "pinv").step(q, dx_r, np.zeros(3))
    assert np.max(np.abs(pinv.u[:4])) > step
    assert any("_accel_" in name for name in pinv.active_bounds)
    for kind in ("hqp", "wqp"):
        ctrl = _ctrl(robot, kind)
        u_prev = np.zeros(4)
        for _ in range(3):  # accelerating: each tick at most one step further
            out = ctrl.step(q, dx_r, np.zeros(3))
            assert np.max(np.abs(out.u[:4] - u_prev)) <= step + 1e-6
            assert any(name.startswith("w_") and "_accel_" in name for name in out.active_bounds)
            u_prev = out.u[:4]
            q = q + out.dq * DT


def test_a_failed_qp_brakes_inside_the_acceleration_bounds_where_zero_is_outside(robot):
    from wmm_qp.control.qp import make_backend
    from wmm_qp.faults import FaultConfig, FaultInjector, FaultyBackend

    q = robot.q0.copy()
    dq_prev = np.zeros(robot.nq)
    dq_prev[0] = 0.3  # the base at 0.3 m/s: 3.9 rad/s on each wheel
    injector = FaultInjector(FaultConfig(solver_raises_s=(0.0, 1.0)))
    ctrl = _ctrl(robot, "hqp", backend=FaultyBackend(make_backend("proxsuite"), injector))
    ctrl.reset(dq_prev)
    injector.now(0.5)
    out = ctrl.step(q, robot.jacobian(q) @ dq_prev, np.zeros(3))
    assert out.status == "fallback" and out.qp_failed
    b = out.bounds
    assert np.max(b.G @ np.zeros(robot.nq) - b.h) > 0.1  # stopping in one tick is out
    assert np.all(b.lb - 1e-12 <= out.dq) and np.all(out.dq <= b.ub + 1e-12)
    assert np.max(b.G @ out.dq - b.h) <= 1e-9
    u_prev = robot.joint_to_wheel_velocity(dq_prev, q)[:4]
    step = robot.params.wheel_accel_max_rad_s2 * DT
    # the wheels slow down by exactly one step, the arm stays at rest
    np.testing.assert_allclose(np.abs(out.u[:4]), np.abs(u_prev) - step, atol=1e-9)
    np.testing.assert_allclose(out.dq[3:], 0.0, atol=1e-12)


def test_brake_without_a_reading_decelerates_inside_the_bounds_and_reaches_rest(robot):
    q = robot.q0.copy()
    dq_prev = np.zeros(robot.nq)
    dq_prev[0] = 0.3  # the base at 0.3 m/s
    step = robot.params.wheel_accel_max_rad_s2 * DT
    for kind in ("pinv", "hqp", "wqp"):
        ctrl = _ctrl(robot, kind)
        ctrl.reset(dq_prev)
        ctrl.step(q, robot.jacobian(q) @ dq_prev, np.zeros(3))
        u = ctrl.dq_prev.copy()
        u_prev = robot.joint_to_wheel_velocity(ctrl.dq_prev, q)[:4]
        for _ in range(40):  # 3.9 rad/s at 0.15 rad/s per tick: at rest within 27 ticks
            out = ctrl.brake()
            b = out.bounds
            assert out.status == "fallback" and not out.qp_failed
            assert np.max(b.G @ out.dq - b.h) <= 1e-9
            assert np.max(np.abs(out.u[:4] - u_prev)) <= step + 1e-9
            u_prev = out.u[:4]
        np.testing.assert_allclose(out.dq, 0.0, atol=1e-12)
        assert np.linalg.norm(u) > 0.1  # it was moving


def test_the_brake_never_loads_a_torque_row_that_q_already_breaks(robot):
    """Random states with a fast previous command (base turning, arm moving) and up to
    40 N: wherever q breaks a torque row, the braking command does not load it further
    (G_v dq <= 0), and it stays inside the tick's bounds. Slowing down along the previous
    command alone, t* d_ref, loaded such a row in about a quarter of them (the base's
    turn rotates a horizontal force in the arm's frame, and the wheels cannot stop in
    one tick). Without the joints' acceleration bound (with it, a joint moving fast into a
    broken row cannot stop within a tick: the next test)."""
    from wmm_qp.testing import random_configuration

    ctrl = _ctrl(robot, "hqp", feae={"enabled": True, "k_N": 5.0},
                 stack={"joint_acceleration": {"enabled": False},
                        "feae": {"arm_velocity_weight": 100.0}})  # fmt: skip
    rng = np.random.default_rng(0)
    broken = loaded_along_d_ref = 0
    for _ in range(700):
        q = random_configuration(robot, rng)
        direction = rng.normal(size=3)
        f = rng.uniform(0.0, 40.0) * direction / np.linalg.norm(direction)
        dq_prev = rng.uniform(-1.0, 1.0, size=robot.nq) * np.r_[0.5, 0.5, np.ones(8)]
        ctrl.reset(dq_prev)
        b = ctrl.assembler.assemble(ctrl.configuration_at(q, np.zeros(6), f), DT)
        if not b.violated.size:
            continue
        broken += 1
        brake = b.braking_command()
        G_v = b.G[b.violated]
        assert np.max(G_v @ brake) <= 1e-9
        assert b.excess(brake) <= 1e-9
        loaded_along_d_ref += bool(np.max(G_v @ b.slow_down()) > 1e-6)
    assert broken > 30 and loaded_along_d_ref > 5  # the states the old brake loaded


def test_the_brake_keeps_the_joints_acceleration_and_loads_a_broken_row_no_more_than_slowing(
    robot,
):
    """The same random states with the joints' acceleration bound: the braking command
    changes no arm joint by more than ddq_max dt, stays inside the tick's bounds, and
    loads a row that q breaks no more than slowing down along the previous command."""
    from wmm_qp.testing import random_configuration

    ctrl = _ctrl(robot, "hqp", feae={"enabled": True, "k_N": 5.0},
                 stack={"feae": {"arm_velocity_weight": 100.0}})  # fmt: skip
    step = np.asarray(robot.params.ddq_max_rad_s2) * DT
    rng = np.random.default_rng(0)
    broken = 0
    for _ in range(300):
        q = random_configuration(robot, rng)
        direction = rng.normal(size=3)
        f = rng.uniform(0.0, 40.0) * direction / np.linalg.norm(direction)
        dq_prev = rng.uniform(-1.0, 1.0, size=robot.nq) * np.r_[0.5, 0.5, np.ones(8)]
        ctrl.reset(dq_prev)
        b = ctrl.assembler.assemble(ctrl.configuration_at(q, np.zeros(6), f), DT)
        brake = b.braking_command()
        assert np.all(np.abs(brake - dq_prev)[3:] <= step + 1e-9)
        assert b.excess(brake) <= 1e-9
        if b.violated.size:
            broken += 1
            G_v = b.G[b.violated]
            assert np.max(G_v @ brake) <= max(np.max(G_v @ b.slow_down()), 0.0) + 1e-9
    assert broken > 10


# One tick of tasks/payload_30n_from_q0.toml (t = 2.35 s, the payload ramping in at 30 N/s):
# the controller's inputs and state, on the run's model (the [realism] seed-0 perturbation).
# The torque-headroom target for joint 2 is just out of reach within the bounds there.
_RAMP_Q = [
    0.021243951792,
    -4.9113956e-05,
    0.000327523252,
    -0.001190902642,
    0.480769763242,
    0.001819853334,
    1.647827023622,
    0.000569454194,
    -0.557330472217,
    -0.0009325313,
]
_RAMP_DX_R = [
    0.000680485753,
    -0.001153956009,
    -0.005056660891,
    0.003922667421,
    -0.004695946005,
    -0.00205766338,
]
_RAMP_F = [-0.178194874573, -0.795464266805, -8.078334795022]
_RAMP_F_LAST = [-0.918627655026, -0.14877967258, -7.388844366861]
_RAMP_RATE = [-5.080198840827, -0.588282168661, -17.496424042263]
_RAMP_DQ_PREV = [
    0.035164926215,
    -0.000737512466,
    0.001473395902,
    -0.001473395902,
    -0.063934310888,
    0.00175689188,
    0.12913345084,
    -0.002646026766,
    -0.071831058709,
    -0.003822356592,
]


def _ramp_tick(robot_model, **cfg):
    ctrl = _ctrl(robot_model, "hqp", **cfg)
    ctrl.reset(np.array(_RAMP_DQ_PREV))
    ctrl.load_rate.rate_n_s = np.array(_RAMP_RATE)
    ctrl.load_rate._f_last = np.array(_RAMP_F_LAST)
    out = ctrl.step(np.array(_RAMP_Q), np.array(_RAMP_DX_R), np.array(_RAMP_F))
    A, b = _objective(ctrl, "torque_headroom").rows(ctrl.configuration)
    return out, A, b


def test_an_unreachable_headroom_target_moves_the_weak_joints_little_when_damped(robot):
    from wmm_qp.sim import RealismConfig
    from wmm_qp.sim.realism import perturbed_robot

    model = perturbed_robot(robot, RealismConfig())
    weak = [2, 3, 5]  # the base's yaw, joint 1, joint 3: ~0 leverage on joint 2's torque
    # undamped (and without the wheel- and joint-acceleration bounds): the level maximises
    # A dq over the bounds, a vertex: the weak joints run at their bounds, the base spins
    levels = [["ee_velocity"], ["torque_headroom"], ["feae"]]
    constraints = ["joint_position", "joint_speed", "wheel_speed", "torque", "load_envelope",
                   "acceleration_torque", "collision"]  # fmt: skip
    undamped = {"levels": levels, "constraints": constraints, "torque": {"load_rate": True}}
    out, A, b = _ramp_tick(model, stack=undamped)
    assert A.shape[0] == 1 and A @ out.dq < b  # the target is out of reach
    assert abs(out.dq[2]) > 0.5 and np.max(np.abs(out.u[:4])) > 5.0
    # the defaults: damped level, wheel-acceleration bound
    out, A, b = _ramp_tick(model)
    assert out.status == "ok"
    assert np.max(np.abs(out.dq[weak])) < 0.1
    assert A @ out.dq > A @ np.array(_RAMP_DQ_PREV)  # still unloading joint 2 faster


def _payload_near_torque_limit(robot, q):
    """A downward payload force (N) that puts the most loaded joint at 99.5% of its bound."""
    ctrl = _ctrl(robot, "hqp")
    lim = 0.95 * robot.params.tau_lim_nm
    lo, hi = 0.0, 200.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        ratio = np.max(np.abs(_state(ctrl, q, (0.0, 0.0, -mid)).tau_s_nm) / lim)
        lo, hi = (mid, hi) if ratio < 0.995 else (lo, mid)
    return np.array([0.0, 0.0, -lo])


def test_torque_cap_holds_for_qp_while_pinv_exceeds_it(robot):
    q = robot.q0.copy()
    f_ext = _payload_near_torque_limit(robot, q)
    probe = _ctrl(robot, "hqp")
    c = _state(probe, q, f_ext)
    lim = 0.95 * robot.params.tau_lim_nm
    i = int(np.argmax(np.abs(c.tau_s_nm) / lim))
    # move along the gradient of that joint's torque magnitude
    direction = np.sign(c.tau_s_nm[i]) * c.dtau_s_dq[i]
    dx_r = c.J @ (direction / np.linalg.norm(direction) * 3.0)

    def tau_next(dq):
        return _state(probe, q + dq * DT, f_ext).tau_s_nm

    pinv = _ctrl(robot, "pinv").step(q, dx_r, f_ext)
    assert abs(tau_next(pinv.dq)[i]) > lim[i]
    assert any("torque" in name for name in pinv.active_bounds)
    for kind in ("hqp", "wqp"):
        out = _ctrl(robot, kind).step(q, dx_r, f_ext)
        assert np.all(np.abs(tau_next(out.dq)) <= lim + 1e-3)  # linearisation error only
        assert out.status != "fallback"


def test_torque_already_over_its_bound_is_reported_and_reduced(robot):
    q = robot.q0.copy()
    f_ext = np.array([0.0, 0.0, -60.0])  # joint 2 well past 0.95 * 40 Nm
    ctrl = _ctrl(robot, "hqp")
    tau0 = _state(ctrl, q, f_ext).tau_s_nm.copy()
    lim = 0.95 * robot.params.tau_lim_nm
    assert np.any(np.abs(tau0) > lim)
    out = ctrl.step(q, np.zeros(6), f_ext)
    assert out.status in ("recovering", "primary_stuck")
    over0 = np.max(np.abs(tau0) - lim)
    over1 = np.max(np.abs(_state(ctrl, q + out.dq * DT, f_ext).tau_s_nm) - lim)
    assert over1 < over0


def test_non_finite_input_gives_the_safe_zero_command(robot):
    for kind in ("pinv", "hqp", "wqp"):
        out = _ctrl(robot, kind).step(robot.q0, np.full(6, np.nan), np.zeros(3))
        assert out.status == "fallback"
        np.testing.assert_array_equal(out.u, 0.0)


def test_unknown_controller_and_solver_names_list_the_choices(robot):
    import dataclasses

    with pytest.raises(UnknownChoiceError, match="hqp"):
        make_controller(
            dataclasses.replace(ControllerConfig(), kind="nope"), FeaeConfig(), robot, DT
        )
    with pytest.raises(UnknownChoiceError, match="proxsuite"):
        _ctrl(robot, "hqp", solver="nope")


def test_static_torque_is_gravity_minus_jt_f_ext_and_its_derivative_matches_fd(robot):
    ctrl = _ctrl(robot, "hqp")
    rng = np.random.default_rng(11)
    q = robot.q0 + rng.normal(0, 0.3, robot.nq)
    f = np.array([5.0, -3.0, -20.0])
    c = _state(ctrl, q, f)
    J = robot.jacobian(q)
    np.testing.assert_allclose(c.tau_s_nm, robot.gravity(q[3:]) - J[:3, 3:].T @ f, atol=1e-10)
    # eq. 23's form: tau_m = J_m^T f_e + tau_g with f_e = -f_ext, the force the EE exerts
    np.testing.assert_allclose(c.tau_s_nm, J[:3, 3:].T @ (-f) + robot.gravity(q[3:]), atol=1e-10)
    D = c.dtau_s_dq.copy()
    fd = np.zeros_like(D)
    for k in range(robot.nq):
        e = np.zeros(robot.nq)
        e[k] = 1e-6
        tp = _state(ctrl, q + e, f).tau_s_nm
        fd[:, k] = (tp - _state(ctrl, q - e, f).tau_s_nm) / 2e-6
    np.testing.assert_allclose(D, fd, atol=1e-6)
    # the sign against pinocchio's own rnea with the force in the last joint's frame
    m, d = robot.pin_model, robot.pin_model.createData()
    pin.forwardKinematics(m, d, q)
    pin.updateFramePlacements(m, d)
    jid = m.frames[robot.ee_frame_id].parentJoint
    p = d.oMf[robot.ee_frame_id].translation
    fext = [pin.Force.Zero() for _ in range(m.njoints)]
    fext[jid] = d.oMi[jid].actInv(pin.Force(f, np.cross(p, f)))
    tau = pin.rnea(m, d, q, np.zeros(robot.nq), np.zeros(robot.nq), fext)
    np.testing.assert_allclose(c.tau_s_nm, tau[3:], atol=1e-10)


def test_feae_reconfiguration_short_run_raises_h_and_holds_the_end_effector():
    from wmm_qp.paths import TASKS_DIR
    from wmm_qp.testing import run_headless

    for kind in ("pinv", "hqp"):
        res = run_headless(
            TASKS_DIR / "feae_reconfiguration.toml", controller={"kind": kind}, duration_s=3.0
        )
        assert res["feae_h_end"] > res["feae_h_start"] + 5e-4
        assert res["ee_drift_max_m"] < 1e-3
        assert res["joint_limit_violations"] == 0
        # the gravity torque on FEAE's model (the bare arm) comes down
        assert res["tau_w_norm_end"] < res["tau_w_norm_start"]


def test_static_torque_at_another_force_equals_an_update_with_that_force(robot):
    ctrl = _ctrl(robot, "hqp")
    q = robot.q0 + np.random.default_rng(12).normal(0, 0.3, robot.nq)
    f_est, f_rated = np.array([4.0, -2.0, -3.0]), np.array([4.0, -2.0, -30.0])
    ref = _state(ctrl, q, f_rated)
    tau_ref, dtau_ref = ref.tau_s_nm.copy(), ref.dtau_s_dq.copy()
    c = _state(ctrl, q, f_est)
    dtau_est = c.dtau_s_dq.copy()
    tau, dtau = c.static_torque_at(f_rated)
    np.testing.assert_allclose(tau, tau_ref, atol=1e-10)
    np.testing.assert_allclose(dtau, dtau_ref, atol=1e-10)
    # and the estimate's own quantities are left as they were
    np.testing.assert_array_equal(c.dtau_s_dq, dtau_est)
    np.testing.assert_array_equal(c.f_ext_world_n, f_est)


def test_with_a_rated_load_the_headroom_task_reconfigures_at_q0_before_any_load(robot):
    from wmm_qp.control.objectives import TorqueHeadroom

    ctrl = _ctrl(robot, "hqp")
    c = _state(ctrl, robot.q0)
    plain = TorqueHeadroom(robot)
    rated = TorqueHeadroom(robot, TorqueHeadroom.Options(rated_load_n=30.0))
    assert plain.rows(c)[0].shape[0] == 0  # q0 holds its own weight with headroom
    A, b = rated.rows(c)
    assert A.shape[0] >= 1  # but not 30 N more: joint 2 asks to come down
    tau_30, dtau_30 = c.static_torque_at(np.array([0.0, 0.0, -30.0]))
    j2 = 1
    assert abs(tau_30[j2]) > robot.params.tau_lim_nm[j2]  # 45 Nm at q0: beyond 40
    np.testing.assert_allclose(A[0], dtau_30[j2] * 0.5)
    # a load above the rated one is taken as it is
    c = _state(ctrl, robot.q0, (0.0, 0.0, -35.0))
    np.testing.assert_allclose(rated.rows(c)[1], plain.rows(c)[1])


def test_past_its_margin_a_joint_may_still_brake_with_half_its_room_to_the_real_limit(robot):
    from wmm_qp.control.constraints import AccelerationTorqueLimit

    dq_prev = np.zeros(robot.nq)
    dq_prev[4] = 0.15  # joint 2 moving
    c = _state(_ctrl(robot, "hqp"), robot.q0, (0.0, 0.0, -20.0), dq_prev)  # j2 near -0.9 lim
    lim, tau = robot.params.tau_lim_nm, c.tau_s_nm
    j, i = 1, 0  # joint 2 past the 0.8 margin, joint 1 well inside it
    assert -lim[j] < tau[j] < -0.8 * lim[j] and abs(tau[i]) < 0.8 * lim[i]
    limit = AccelerationTorqueLimit(robot, AccelerationTorqueLimit.Options(margin=0.8))
    k = limit.k_v
    box = limit.compute(c, DT)
    lo, hi = box.lb, box.ub
    room = abs(tau[j]) + 0.5 * (lim[j] - abs(tau[j]))
    # slowing joint 2 down asks more negative torque: allowed up to half the way to -tau_lim
    # (with 0.8 tau_lim alone its lower bound would be above 0.15: it could never slow down)
    np.testing.assert_allclose(lo[3 + j], 0.15 - (room - abs(tau[j])) / k[j])
    assert lo[3 + j] < 0.15
    # a joint inside its margin keeps s tau_lim, and s = 1 is the plain box
    np.testing.assert_allclose(hi[3 + i], (0.8 * lim[i] - tau[i]) / k[i])
    hi1 = AccelerationTorqueLimit(robot).compute(c, DT).ub
    np.testing.assert_allclose(hi1[3 + j], 0.15 + (lim[j] - tau[j]) / k[j])
