"""pytest fixtures for tests of wmm_qp stacks, registered as a pytest plugin (entry point
``pytest11: wmm_qp``) when wmm_qp is installed; nothing to import in a conftest.

- ``wmm_robot``: the project's robot model (loaded once per session);
- ``wmm_controller``: a factory, ``wmm_controller("hqp", solver=..., stack=...)`` on that
  robot (:func:`wmm_qp.testing.make`);
- ``wmm_run``: a factory, ``wmm_run("my_task.toml", duration_s=2.0)`` -> metrics
  (:func:`wmm_qp.testing.run_headless`);
- ``wmm_rng``: a numpy Generator seeded from the test's name (the same draws every run).
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest


@pytest.fixture(scope="session")
def wmm_robot():
    from wmm_qp.robot import RobotModel

    return RobotModel()


@pytest.fixture
def wmm_controller(wmm_robot):
    from wmm_qp.testing import make

    def factory(kind: str = "hqp", **kwargs):
        kwargs.setdefault("robot", wmm_robot)
        return make(kind, **kwargs)

    return factory


@pytest.fixture
def wmm_run():
    from wmm_qp.testing import run_headless

    return run_headless


@pytest.fixture
def wmm_rng(request) -> np.random.Generator:
    return np.random.default_rng(zlib.crc32(request.node.nodeid.encode()))
