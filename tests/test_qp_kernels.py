"""The QP layer's compiled kernels give the numbers of the plain numpy formulas they
replaced (recomputed here), to 1e-12 where they sum in another order."""

from __future__ import annotations

import numpy as np
import pytest

from wmm_qp.control.qp import levels
from wmm_qp.control.qp.daqp_direct import BIG, _Single
from wmm_qp.control.qp.problem import HardConstraints, QpProblem

RNG = np.random.default_rng(21)


def _plain_violation(G, h, lb, ub, x):
    worst = 0.0
    if G is not None and G.shape[0]:
        worst = max(worst, float(np.max(G @ x - h, initial=0.0)))
    if lb is not None:
        worst = max(worst, float(np.max(lb - x, initial=0.0)))
    if ub is not None:
        worst = max(worst, float(np.max(x - ub, initial=0.0)))
    return worst


def _random_hard(n=10, m_g=7, with_g=True, with_lb=True, with_ub=True):
    G = RNG.normal(size=(m_g, n)) if with_g else None
    h = RNG.normal(size=m_g) if with_g else None
    lb = -RNG.uniform(0.0, 1.0, n) if with_lb else None
    ub = RNG.uniform(0.0, 1.0, n) if with_ub else None
    if lb is not None:
        lb[::3] = -np.inf
    if ub is not None:
        ub[1::4] = np.inf
    return HardConstraints(G, h, lb, ub)


@pytest.mark.parametrize("with_g", [True, False])
@pytest.mark.parametrize("with_lb", [True, False])
@pytest.mark.parametrize("with_ub", [True, False])
def test_the_compiled_violation_equals_the_numpy_formula(with_g, with_lb, with_ub):
    for _ in range(20):
        hard = _random_hard(with_g=with_g, with_lb=with_lb, with_ub=with_ub)
        x = RNG.normal(size=10)
        want = _plain_violation(hard.G, hard.h, hard.lb, hard.ub, x)
        assert hard.violation(x) == pytest.approx(want, rel=1e-12, abs=1e-14)
    assert HardConstraints(np.zeros((0, 3)), np.zeros(0)).violation(np.ones(3)) == 0.0


def test_rows_met_equals_the_numpy_formula():
    for _ in range(50):
        A, b = RNG.normal(size=(6, 10)), RNG.normal(size=6)
        x = np.linalg.lstsq(A, b, rcond=None)[0] + RNG.normal(size=10) * 10.0 ** RNG.uniform(
            -12, -3
        )
        worst = np.abs(A @ x - b).max()
        for rtol in (1e-9, 1e-6):
            want = worst <= rtol * (1.0 + np.abs(b).max())
            assert levels.rows_met(A, b, x, rtol) == want


def test_put_hard_writes_the_arrays_np_minimum_and_np_maximum_gave():
    for with_g in (True, False):
        hard = _random_hard(with_g=with_g)
        m_g = 7 if with_g else 0
        st = _Single(10, m_g, 0)
        st.fill(QpProblem(np.eye(10), np.zeros(10), hard.G, hard.h, None, None, hard.lb, hard.ub))
        assert np.array_equal(st.bu[:10], np.minimum(hard.ub, BIG))
        assert np.array_equal(st.bl[:10], np.maximum(hard.lb, -BIG))
        if with_g:
            assert np.array_equal(st.A, hard.G)
            assert np.array_equal(st.bu[10:], np.minimum(hard.h, BIG))
        st.fill(QpProblem(np.eye(10), np.zeros(10)))
        assert (st.bu[:10] == BIG).all() and (st.bl[:10] == -BIG).all()


def test_the_level_and_the_bounds_on_the_free_directions_equal_the_numpy_products():
    A_above = RNG.normal(size=(6, 10))
    N = np.linalg.svd(A_above)[2][6:].T
    hard = _random_hard()
    x0 = RNG.normal(size=10) * 0.1
    A, b = RNG.normal(size=(11, 10)), RNG.normal(size=11)
    M, r, G_z, h_z = levels._on_free_directions(N, x0, A, b, hard.G, hard.h, hard.lb, hard.ub)
    np.testing.assert_allclose(M, A @ N, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(r, b - A @ x0, rtol=1e-12, atol=1e-13)
    up, lo = np.isfinite(hard.ub), np.isfinite(hard.lb)
    rows = np.vstack([hard.G @ N, N[up], -N[lo]])
    rhs = np.maximum(np.concatenate([hard.h - hard.G @ x0, hard.ub[up] - x0[up],
                                     x0[lo] - hard.lb[lo]]), 0.0)  # fmt: skip
    np.testing.assert_allclose(G_z, rows, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(h_z, rhs, rtol=1e-12, atol=1e-13)
    on = levels.rows_on(N, x0, hard)
    np.testing.assert_array_equal(on.G, G_z)
    assert levels.rows_on(N, x0, HardConstraints()).G is None


def test_the_met_rows_and_the_normal_equations_equal_the_numpy_formulas():
    M, r = RNG.normal(size=(6, 4)), RNG.normal(size=6)
    hard = _random_hard(n=4)
    t = levels.EXACT_TOL * (1.0 + np.abs(r).max())
    G_met, h_met = levels._met_rows(hard.G, hard.h, M, r)
    assert np.array_equal(G_met, np.vstack([hard.G, M, -M]))
    assert np.array_equal(h_met, np.concatenate([hard.h, r + t, t - r]))
    G_met, h_met = levels._met_rows(None, None, M, r)
    assert np.array_equal(G_met, np.vstack([M, -M]))
    P, c = levels._normal_equations(M, r, 1e-3)
    np.testing.assert_allclose(P, M.T @ M + 1e-3 * np.eye(4), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(c, -(M.T @ r), rtol=1e-12, atol=1e-14)
    assert np.array_equal(P, P.T)


def test_one_svd_gives_the_null_space_and_the_singular_values_numpy_gives():
    for rank in (6, 4, 0):
        A = RNG.normal(size=(6, rank)) @ RNG.normal(size=(rank, 10)) if rank else np.zeros((6, 10))
        N, s = levels._null_space(A)
        _, s_np, vt = np.linalg.svd(A)
        np.testing.assert_allclose(s, s_np, rtol=1e-12, atol=1e-12)
        assert N.shape == (10, 10 - rank)
        # the same subspace, an orthonormal basis of it
        np.testing.assert_allclose(N.T @ N, np.eye(10 - rank), atol=1e-12)
        P_np = vt[rank:].T @ vt[rank:]
        np.testing.assert_allclose(N @ N.T, P_np, atol=1e-12)
        np.testing.assert_allclose(levels._singular_values(A), s_np, rtol=1e-12, atol=1e-12)


def test_the_headroom_rows_equal_the_numpy_formula():
    from wmm_qp.control.objectives.torque_headroom import _over_rows, _predicted

    T = 0.5
    for _ in range(50):
        tau, r = RNG.normal(0, 20, 7), RNG.normal(0, 20, 7)
        r[RNG.integers(0, 7)] = 0.0
        tau_max = RNG.uniform(5.0, 30.0, 7)
        dtau = RNG.normal(size=(7, 10))
        rising = np.where(np.sign(r) == np.sign(tau), r, 0.0)
        tau_p = tau + rising * T
        over = np.abs(tau_p) > tau_max
        got = _predicted(tau, r, T, tau_max)
        if not over.any():
            assert got is None
            continue
        assert np.array_equal(got, tau_p)
        A, b = _over_rows(dtau, got, T, tau_max)
        assert np.array_equal(A, dtau[over] * T)
        assert np.array_equal(b, np.sign(tau_p[over]) * tau_max[over] - tau_p[over])


def test_stacked_weighted_rows_equal_np_vstack():
    from wmm_qp.control.stack.stack import _stack_scaled

    A1, b1, A2, b2 = (
        RNG.normal(size=(10, 10)),
        RNG.normal(size=10),
        RNG.normal(size=(3, 10)),
        RNG.normal(size=3),
    )
    A, b = _stack_scaled(A1, b1, 1.0, A2, b2, 0.3)
    assert np.array_equal(A, np.vstack([1.0 * A1, 0.3 * A2]))
    assert np.array_equal(b, np.concatenate([1.0 * b1, 0.3 * b2]))


def test_the_clipped_command_and_its_worst_row_equal_the_numpy_formula():
    from wmm_qp.control.solve import _clipped

    for m_g in (0, 9):
        hard = _random_hard(m_g=m_g)
        x = RNG.normal(size=10)
        dq, worst = _clipped(x, hard.lb, hard.ub, hard.G, hard.h)
        want = np.minimum(np.maximum(x, hard.lb), hard.ub)
        assert np.array_equal(dq, want)
        if m_g:
            assert worst == pytest.approx(float((hard.G @ want - hard.h).max()), rel=1e-12)
        else:
            assert worst == -np.inf


def test_a_well_conditioned_lowest_level_becomes_the_cost_and_a_rank_deficient_one_not():
    from wmm_qp.control.qp.daqp_hierarchical import _put_cost

    H, f = np.empty((10, 10)), np.empty(10)
    A, b = np.diag(RNG.uniform(1.0, 10.0, 10)), RNG.normal(size=10)
    A = np.vstack([A, 0.3 * RNG.normal(size=(2, 10))])
    b = np.concatenate([b, RNG.normal(size=2)])
    assert _put_cost(A, b, 1e-10, H, f)
    np.testing.assert_allclose(H, A.T @ A + 1e-10 * np.eye(10), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(f, -(A.T @ b), rtol=1e-12, atol=1e-14)
    assert not _put_cost(A[:7], b[:7], 1e-10, H, f)  # fewer rows than variables
    tall = np.vstack([A[:9], A[:3]])  # 12 rows of rank 9
    assert not _put_cost(tall, np.zeros(12), 1e-10, H, f)
    assert not _put_cost(np.diag([1.0] * 9 + [1e-3]), np.zeros(10), 1e-10, H, f)  # cond 1e6


def test_the_proximal_step_terms_equal_the_numpy_formulas():
    M, r, z, z2 = (
        RNG.normal(size=(6, 4)),
        RNG.normal(size=6),
        RNG.normal(size=4),
        RNG.normal(size=4),
    )
    P, c = M.T @ M, -(M.T @ r)
    P_mu, c_mu = levels._proximal(P, c, 1e-3, z)
    np.testing.assert_array_equal(P_mu, P + 1e-3 * np.eye(4))
    np.testing.assert_array_equal(c_mu, c - 1e-3 * z)
    e = M @ z - r
    assert levels._objective(M, r, z) == pytest.approx(float(e @ e), rel=1e-12)
    assert levels._max_step(z2, z) == float(np.abs(z2 - z).max())
