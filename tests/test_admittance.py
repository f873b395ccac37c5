"""The admittance filter: steady speed F / B on damping axes, F / K offset on stiff ones."""

from __future__ import annotations

import numpy as np
import pytest

from wmm_qp.control.admittance import AdmittanceConfig, AdmittanceFilter, AdmittanceState


@pytest.mark.parametrize("dt", [0.001, 0.01, 0.1, 1.0])
def test_steady_force_on_a_damping_axis_gives_speed_force_over_damping(dt):
    filt, s = AdmittanceFilter(AdmittanceConfig(), dt), AdmittanceState.rest()
    f = np.array([14.0, 10.9, 0.0])
    for _ in range(int(20.0 / dt)):
        s = filt.next(s, f)
    np.testing.assert_allclose(s.dx_e_m_s[:2], f[:2] / 200.0, rtol=1e-6)


@pytest.mark.parametrize("dt", [0.001, 0.01, 1.0])
def test_steady_force_on_the_stiff_axis_settles_at_force_over_stiffness(dt):
    filt, s = AdmittanceFilter(AdmittanceConfig(), dt), AdmittanceState.rest()
    for _ in range(int(60.0 / dt)):
        s = filt.next(s, np.array([0.0, 0.0, -30.0]))
    assert s.x_e_m[2] == pytest.approx(-30.0 / 1500.0, rel=1e-6)
    assert abs(s.dx_e_m_s[2]) < 1e-9


def test_filter_matches_the_continuous_step_response_at_a_fine_rate():
    # pure damping, M = 100, B = 200: v(t) = F/B (1 - exp(-B t / M))
    filt, s = AdmittanceFilter(AdmittanceConfig(), 1e-4), AdmittanceState.rest()
    for _ in range(5000):  # 0.5 s
        s = filt.next(s, np.array([10.0, 0.0, 0.0]))
    assert s.dx_e_m_s[0] == pytest.approx(10.0 / 200.0 * (1 - np.exp(-2.0 * 0.5)), rel=1e-3)


def test_a_step_the_caller_does_not_keep_leaves_the_state_where_it_was():
    filt, s = AdmittanceFilter(AdmittanceConfig(), 0.01), AdmittanceState.rest()
    s = filt.next(s, np.array([20.0, 0.0, 0.0]))
    x, v = s.x_e_m.copy(), s.dx_e_m_s.copy()
    filt.next(s, np.array([500.0, 0.0, 0.0]))  # proposed, not kept (a tick that held still)
    np.testing.assert_array_equal(s.x_e_m, x)
    np.testing.assert_array_equal(s.dx_e_m_s, v)


def test_nonpositive_time_step_is_refused():
    with pytest.raises(ValueError, match="dt_s"):
        AdmittanceFilter(AdmittanceConfig(), 0.0)
