"""Shared fixtures: the real robot model, loaded once per session."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import settings

from wmm_qp.robot import RobotModel

# Property tests are derandomized by default, so CI sees the same examples every run; a
# wider random search: pytest --hypothesis-profile=explore
settings.register_profile("default", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", deadline=None, max_examples=500, print_blob=True)
settings.load_profile("default")


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel()


def random_configuration(robot: RobotModel, rng: np.random.Generator) -> np.ndarray:
    """A random q inside the joint limits (continuous joints in [-pi, pi])."""
    lo = np.where(np.isfinite(robot.q_lower), robot.q_lower, -np.pi)
    hi = np.where(np.isfinite(robot.q_upper), robot.q_upper, np.pi)
    q = rng.uniform(lo, hi)
    q[:2] = rng.uniform(-2.0, 2.0, size=2)
    return q
