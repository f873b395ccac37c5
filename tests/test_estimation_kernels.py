"""The observer's compiled kernels against the numpy formulas they replaced, bit for bit."""

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import get_lapack_funcs

from wmm_qp.estimation.axis_deadband import Deadband
from wmm_qp.estimation.base import LAMBDA_M, SIGMA_DAMP_M, ForceObserver, _estimate_step
from wmm_qp.estimation.lapack import gesv, posv_upper
from wmm_qp.estimation.ndob import _ndob_step
from wmm_qp.robot.interface import SensorReading
from wmm_qp.robot.model import arm_mass
from wmm_qp.runtime.guard import IMPLAUSIBLE, NONFINITE, SensorGuard

_dgesv = get_lapack_funcs("gesv", (np.zeros(1),))
_dposv = get_lapack_funcs("posv", (np.zeros(1),))


def test_compiled_lapack_calls_equal_scipys():
    rng = np.random.default_rng(3)
    for n in (3, 7):
        for _ in range(100):
            A = rng.normal(size=(n, n))
            b = rng.normal(size=n)
            x = b.copy()
            assert gesv(np.asfortranarray(A), x) == 0
            assert x.tobytes() == _dgesv(A, b)[2].tobytes()
            S = A @ A.T + 0.1 * np.eye(n)
            x = b.copy()
            assert posv_upper(np.asfortranarray(S), x) == 0
            assert x.tobytes() == _dposv(S, b)[1].tobytes()
    x = np.ones(3)
    assert gesv(np.zeros((3, 3), order="F"), x) > 0
    assert posv_upper(-np.eye(3, order="F"), np.ones(3)) > 0


def _ndob_numpy(M, nle, dq, tau_m, F, X, X_inv, z, dt, first):
    """The NDOB step as numpy wrote it (estimation/ndob.py before the kernel)."""
    p = X_inv @ dq
    if first:
        z = -p
    else:
        w = nle + F - tau_m - p
        A = M @ X
        rhs = A @ z
        rhs += dt * w
        A.ravel()[:: 7 + 1] += dt
        _, _, z, info = _dgesv(A, rhs)
        assert info == 0
    return z, z + p


def test_ndob_step_equals_the_numpy_step(robot):
    m, d = robot.pin_model, robot.pin_model.createData()
    rng = np.random.default_rng(4)
    X = np.linalg.inv(20.0 * arm_mass(pin.crba(m, d, robot.q0)))
    X_inv = np.linalg.inv(X)
    for k in range(60):
        q = robot.q0.copy()
        q[:3] = 0.0
        q[3:] += rng.normal(0, 0.3, 7)
        v = np.zeros(10)
        v[3:] = rng.normal(0, 0.5, 7)
        M_full = pin.crba(m, d, q)
        nle_full = pin.nonLinearEffects(m, d, q, v)
        dq, tau, F, z0 = v[3:].copy(), rng.normal(0, 5, 7), rng.normal(0, 1, 7), rng.normal(0, 3, 7)
        first = k % 10 == 0
        z_ref, tau_ref = _ndob_numpy(
            arm_mass(M_full), nle_full[3:], dq, tau, F, X, X_inv, z0.copy(), 0.01, first
        )
        z, tau_d = z0.copy(), np.empty(7)
        assert _ndob_step(M_full, nle_full, dq, tau, F, X, X_inv, 0.01, first, z, tau_d)
        assert z.tobytes() == z_ref.tobytes()
        assert tau_d.tobytes() == tau_ref.tobytes()


def _fit_numpy(J_m, tau_d):
    """The force map as numpy wrote it (estimation/base.py before the kernel)."""
    a, b = J_m @ J_m.T, J_m @ tau_d
    lam_min = np.linalg.eigvalsh(a)[0]
    if lam_min < SIGMA_DAMP_M**2:
        a = a + LAMBDA_M**2 * (1.0 - max(lam_min, 0.0) / SIGMA_DAMP_M**2) * np.eye(3)
    _, f, info = _dposv(a, b)
    return f if info == 0 else np.linalg.solve(a, b)


def test_force_map_and_residual_equal_the_numpy_formulas(robot):
    rng = np.random.default_rng(5)
    tau_lim_inv = 1.0 / robot.params.tau_lim_nm
    stretched = robot.q0.copy()
    stretched[3:] = 0.0  # the arm straight up: J_m singular
    for k in range(80):
        q = (stretched if k % 4 == 0 else robot.q0).copy()
        q += rng.normal(0, 1e-3 if k % 4 == 0 else 0.3, 10)
        J = robot.jacobian(q)
        J_m = J[:3, 3:]
        raw, offset = rng.normal(0, 5, 7), rng.normal(0, 0.5, 7)
        tau_ref = raw - offset
        f_ref = _fit_numpy(J_m, tau_ref)
        ratio_ref = float(np.max(np.abs(tau_ref - J_m.T @ f_ref) * tau_lim_inv))
        tau_d, f = np.empty(7), np.empty(3)
        ratio = _estimate_step(J, raw, offset, tau_lim_inv, tau_d, f)
        assert tau_d.tobytes() == tau_ref.tobytes()
        # the damped branch's eigenvalue is numba's LAPACK call, not numpy's: last digits
        np.testing.assert_allclose(f, f_ref, rtol=1e-12, atol=1e-12)
        assert ratio == pytest.approx(ratio_ref, rel=1e-12, abs=1e-15)
        if k % 4:
            assert f.tobytes() == f_ref.tobytes() and ratio == ratio_ref
        np.testing.assert_array_equal(ForceObserver._fit(J_m, tau_ref), f)
    raw[2] = math.nan
    assert math.isnan(_estimate_step(J, raw, offset, tau_lim_inv, tau_d, f))


def test_deadband_equals_the_numpy_formula():
    rng = np.random.default_rng(6)
    for width, filt, hyst in ((3.0, 0.2, 0.3), (3.0, 0.0, 0.0), (1.0, 0.05, 0.5)):
        db = Deadband(width, filt, hyst)
        f_lp, on, started = np.zeros(3), np.zeros(3, dtype=bool), False
        for k in range(400):
            f = rng.normal(0, 3, 3) + (5.0 if 100 < k < 200 else 0.0)
            dt = 0.01 + 0.002 * rng.random()
            if filt > 0 and started:
                f_lp += (1.0 - math.exp(-dt / filt)) * (np.abs(f) - f_lp)
            else:
                f_lp[:] = np.abs(f)
            started = True
            level = f_lp
            on = np.where(on, level >= db.off_n, level >= width)
            out = db.apply(f, dt)
            assert out.tobytes() == np.where(on, f, 0.0).tobytes()
            assert db.f_lp_n.tobytes() == f_lp.tobytes()
            np.testing.assert_array_equal(db.on, on)


def test_guard_reading_checks_equal_the_elementwise_tests():
    tau_lim = np.full(7, 10.0)
    good = SensorReading(0.0, np.zeros(10), np.zeros(10), np.full(7, 12.4))
    assert SensorGuard(tau_lim).check(good) == 0
    for name, n in (("q", 10), ("dq", 10), ("tau_m_nm", 7)):
        for bad in (math.nan, math.inf, -math.inf):
            arrays = {"q": np.zeros(10), "dq": np.zeros(10), "tau_m_nm": np.zeros(7)}
            arrays[name][n - 1] = bad
            assert SensorGuard(tau_lim).check(SensorReading(0.0, **arrays)) == NONFINITE
    tau = np.zeros(7)
    tau[3] = -12.6  # beyond 1.25 tau_lim
    guard = SensorGuard(tau_lim)
    assert guard.check(SensorReading(0.0, np.zeros(10), np.zeros(10), tau)) == IMPLAUSIBLE
    assert guard.check(SensorReading(math.nan, np.zeros(10), np.zeros(10), tau)) == NONFINITE
