"""The mecanum base moves as a mecanum base should."""

from __future__ import annotations

import numpy as np
import pytest

from wmm_qp.robot.mecanum import MecanumBase


@pytest.fixture
def base() -> MecanumBase:
    return MecanumBase(0.076, 0.25, 0.22)


def test_equal_wheel_speeds_drive_straight_ahead_in_the_base_frame(base):
    v = base.base_velocity(np.full(4, 2.0), theta_b=0.0)
    np.testing.assert_allclose(v, [2.0 * 0.076, 0.0, 0.0], atol=1e-15)
    v = base.base_velocity(np.full(4, 2.0), theta_b=np.pi / 2)  # heading +y in the world
    np.testing.assert_allclose(v, [0.0, 2.0 * 0.076, 0.0], atol=1e-15)


def test_sideways_pattern_moves_left_without_turning(base):
    v = base.base_velocity(np.array([-1.0, 1.0, 1.0, -1.0]), theta_b=0.0)
    np.testing.assert_allclose(v, [0.0, 0.076, 0.0], atol=1e-15)


def test_spin_pattern_turns_on_the_spot_counterclockwise(base):
    v = base.base_velocity(np.array([-1.0, 1.0, -1.0, 1.0]), theta_b=0.7)
    np.testing.assert_allclose(v[:2], 0.0, atol=1e-15)
    assert v[2] == pytest.approx(0.076 / (0.25 + 0.22))


def test_wheel_speeds_invert_the_base_velocity_at_any_heading(base):
    rng = np.random.default_rng(0)
    for _ in range(20):
        theta = rng.uniform(-np.pi, np.pi)
        dq_b = rng.normal(size=3)
        np.testing.assert_allclose(base.base_velocity(base.wheel_speeds(dq_b, theta), theta), dq_b)


def test_nonpositive_geometry_is_refused():
    with pytest.raises(ValueError, match="l1_m"):
        MecanumBase(0.076, 0.0, 0.22)
