"""Property-based tests (hypothesis) of the QP controllers over random configurations,
references, forces and bounds: every command finite and inside every bound (1e-6).

The bounds are re-derived here from the robot's limits, not read from the controller.
That hqp equals eq. 2 when no bound is active is
test_controllers.py::test_strict_qp_equals_pseudoinverse_when_no_bound_is_active; the
weighted wqp's distance to eq. 2 is bounded below.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from wmm_qp.control import ControllerConfig, make_controller
from wmm_qp.control.feae import FeaeConfig
from wmm_qp.control.objectives.feae import feae_at
from wmm_qp.testing import make

DT = 0.01
TOL = 1e-6
# the QP controllers give an already-violated torque row this much room (Nm) after their
# recovery level, so that later levels are not pinned to a point (control/hqp.py, _recover)
RECOVERY_ROOM_NM = 1e-4
SETTINGS = settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


def _configuration(robot, draw) -> np.ndarray:
    """Anywhere inside the joint limits, limits included; base anywhere, any heading."""
    q = np.zeros(robot.nq)
    for i in range(robot.nq):
        lo, hi = robot.q_lower[i], robot.q_upper[i]
        lo = -np.pi if not np.isfinite(lo) else lo
        hi = np.pi if not np.isfinite(hi) else hi
        q[i] = draw(st.floats(lo, hi))
    q[:2] = [draw(st.floats(-2.0, 2.0)), draw(st.floats(-2.0, 2.0))]
    return q


def _vector(draw, n: int, bound: float) -> np.ndarray:
    return np.array([draw(st.floats(-bound, bound)) for _ in range(n)])


def _static_torque(robot, q, f_ext):
    """tau_s = g(q_m) - J_m^T f_ext (Nm), from the robot model directly."""
    return robot.gravity(q[3:]) - robot.jacobian(q)[:3, 3:].T @ f_ext


@SETTINGS
@given(data=st.data(), kind=st.sampled_from(["hqp", "wqp"]))
def test_qp_commands_are_finite_and_inside_every_bound(robot, data, kind):
    draw = data.draw
    s, torque_margin = draw(st.floats(0.2, 1.0)), draw(st.floats(0.5, 1.0))
    m, gain = draw(st.floats(0.0, 0.2)), draw(st.floats(0.1, 1.0))
    blocks = {"joint_speed": {"scale": s}, "wheel_speed": {"scale": s},
              "torque": {"margin": torque_margin},
              "joint_position": {"margin_rad": m, "gain": gain}}  # fmt: skip
    ctrl = make(kind, robot=robot, dt_s=DT, stack=blocks)
    q = _configuration(robot, draw)
    dx_r = _vector(draw, 6, 1.0)
    f_ext = _vector(draw, 3, 60.0)
    out = ctrl.step(q, dx_r, f_ext)
    dq, u = out.dq, out.u
    assert np.all(np.isfinite(dq)) and np.all(np.isfinite(u)), out.status

    assert np.all(np.abs(dq[3:]) <= s * np.asarray(robot.params.dq_max_rad_s) + TOL)
    assert np.all(np.abs(u[:4]) <= s * robot.params.wheel_speed_max_rad_s + TOL)
    np.testing.assert_allclose(u, robot.joint_to_wheel_velocity(dq, q), atol=1e-12)

    # position: one tick never crosses the margin-reduced limit, nor goes further past it
    up, lo = np.isfinite(robot.q_upper), np.isfinite(robot.q_lower)
    hi_pos = robot.q_upper[up] - m
    lo_pos = robot.q_lower[lo] + m
    assert np.all(dq[up] <= np.maximum(0.0, (hi_pos - q[up]) / DT) + TOL)
    assert np.all(dq[lo] >= np.minimum(0.0, (lo_pos - q[lo]) / DT) - TOL)

    # torque: the linearised static torque after the tick inside +-margin tau_lim, or no
    # worse than now on a joint already beyond it
    lim = torque_margin * np.asarray(robot.params.tau_lim_nm, dtype=float)
    tau = _static_torque(robot, q, f_ext)
    np.testing.assert_allclose(ctrl.configuration.tau_s_nm, tau, atol=1e-9)
    tau_next = tau + ctrl.configuration.dtau_s_dq @ dq * DT
    allowed = np.where(np.abs(tau) > lim, np.abs(tau) + RECOVERY_ROOM_NM, lim)
    assert np.all(np.abs(tau_next) <= allowed + TOL), (out.status, tau, tau_next, lim)


@settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much],
)
@given(data=st.data())
def test_weighted_qp_approaches_eq2_within_its_weight_bound_when_nothing_is_active(robot, data):
    """Unbounded, wqp's end-effector error is -(I + w J J^T)^-1 (dx_r - J dq_N): its norm
    is at most ||dx_r - J dq_N|| / (1 + w sigma_min(J)^2) (wmm_qp/control/hqp.py, wqp)."""
    draw = data.draw
    ctrl = make_controller(ControllerConfig(kind="wqp"), FeaeConfig(), robot, DT)
    q = _configuration(robot, draw)
    lo, hi = np.isfinite(robot.q_lower), np.isfinite(robot.q_upper)
    assume(np.all(q[hi] < robot.q_upper[hi] - 0.4) and np.all(q[lo] > robot.q_lower[lo] + 0.4))
    J = robot.jacobian(q)
    sigma = np.linalg.svd(J, compute_uv=False)[-1]
    assume(sigma > 0.05)
    dx_r = _vector(draw, 6, 0.01)  # small: from rest, the per-tick change bounds stay idle
    out = ctrl.step(q, dx_r, np.zeros(3))
    assume(out.status == "ok" and not out.active_bounds)
    dq_n = feae_at(ctrl.configuration, ctrl.feae)[1]
    w = ctrl.stack.primary.weight
    bound = np.linalg.norm(dx_r - J @ dq_n) / (1.0 + w * sigma**2)
    assert np.linalg.norm(J @ out.dq - dx_r) <= bound * (1 + 1e-6) + 1e-9
