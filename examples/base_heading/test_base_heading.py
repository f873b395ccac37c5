"""A user's own tests of a stack with a custom objective, on wmm_qp's public testing API
and its pytest fixtures (wmm_robot, wmm_controller, wmm_run: no conftest needed)."""

from pathlib import Path

import numpy as np
import pytest

from wmm_qp.testing import command_at, eq2, no_bound_active, random_configuration

TASK = Path(__file__).with_name("heading_walk.toml")
STACK = {
    "levels": [["ee_velocity"], ["heading"], ["feae"]],
    "constraints": ["joint_position", "joint_speed", "wheel_speed"],
    "heading": {"type": "base_heading", "gain": 1.0},
}


def test_without_a_lead_the_stack_is_still_eq2_where_no_bound_is_active(
    wmm_controller, wmm_robot, wmm_rng
):
    hqp = wmm_controller("hqp", solver="daqp-hier", stack=STACK)
    checked = 0
    for _ in range(30):
        q = random_configuration(wmm_robot, wmm_rng)
        dx_r = np.zeros(6)
        dx_r[3:] = wmm_rng.normal(0.0, 0.01, 3)  # turning in place: no horizontal lead
        out = command_at(hqp, q, dx_r)
        if no_bound_active(out) and np.linalg.svd(wmm_robot.jacobian(q))[1][-1] > 0.05:
            np.testing.assert_allclose(out.dq, eq2(hqp, q, dx_r), atol=1e-6)
            checked += 1
    assert checked >= 10


def test_a_lead_turns_the_base_toward_it_and_the_handle_still_follows(wmm_controller, wmm_robot):
    hqp = wmm_controller("hqp", solver="daqp-hier", stack=STACK)
    q = wmm_robot.params.configuration("q_feae")
    dx_r = np.array([0.0, 0.05, 0.0, 0.0, 0.0, 0.0])  # led to the left (+y)
    out = command_at(hqp, q, dx_r)
    assert out.dq[2] > 0.0  # the base turns left, toward the lead
    assert out.primary_residual < 1e-6  # the end effector's twist is met all the same


@pytest.mark.parametrize("kind", ["hqp"])
def test_the_task_file_runs_headless_with_every_bound_held(wmm_run, kind):
    m = wmm_run(TASK, controller={"kind": kind}, duration_s=6.0)
    assert m["torque_saturation_ticks"] == 0 and m["joint_limit_violations"] == 0
    assert m["nan_commands"] == 0 and m["fallback_ticks"] == 0
