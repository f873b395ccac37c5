"""The cane never drops its user: the command never jumps, the arm stays where it can hold.

Short closed-loop runs on the MuJoCo plant where the surroundings stop the base but not the
arm (a low box the arm reaches over, a box to one side of the lead), each checked against
the joints' published acceleration limits, the plant's torque saturation and the handle's
height."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from wmm_qp.runtime.run import run_task
from wmm_qp.status import FALLBACK, SAFETY_STOP, WATCHDOG_HOLD, status_code
from wmm_qp.task import load_task

_TASK = """
name = "low_obstacle"
mode = "closed_loop"
q0 = "q_feae"
duration_s = {duration}
control_dt_s = 0.01

[controller]
kind = "hqp"
solver = "daqp-hier"

[stack.feae]
arm_velocity_weight = 100.0
base_yaw_weight = 10000.0

[feae]
enabled = true
converged_rate_per_s = 0.001

[observer]
kind = "ndob"
tare_s = 1.0

[[obstacles]]
name = "low_box"
shape = "box"
pos_m = [{x}, {y}, 0.0]
size_m = [0.3, 1.2, {height}]

[[forces]]
start_s = 1.5
end_s = {duration}
ramp_s = 1.0
kind = "user"
force_world_n = [{fx}, {fy}, 0.0]
"""


def _run(tmp_path, **kw):
    path = tmp_path / "low_obstacle.toml"
    path.write_text(textwrap.dedent(_TASK.format(**kw)))
    return run_task(load_task(path))


# members of the family: a box at the base's height of a kerb, a table, led head-on and
# at an angle (the shipped low-table task is another)
@pytest.mark.parametrize(
    ("x", "y", "height", "fx", "fy"),
    [(1.25, 0.0, 0.15, 24.0, 0.0), (1.3, 0.2, 0.4, 20.0, 6.0)],
)
def test_a_low_obstacle_stops_the_handle_without_a_jump_or_a_saturated_joint(
    tmp_path, robot, x, y, height, fx, fy
):
    res = _run(tmp_path, duration=14.0, x=x, y=y, height=height, fx=fx, fy=fy)
    log, m = res.log, res.metrics
    assert m["min_clearance_m"] is not None and m["min_clearance_m"] > 0.045  # it got there
    assert m["primary_task_stuck_ticks"] > 100  # and was held back by a bound
    # the command never changes by more than a joint can accelerate in a tick
    step = np.asarray(robot.params.ddq_max_rad_s2) * 0.01
    du = np.abs(np.diff(log["u_cmd"][:, 4:], axis=0))
    assert np.all(du <= step + 1e-9)
    assert m["torque_saturation_ticks"] == 0
    # the handle never sinks (no load: the admittance predicts no sink); held back, the
    # level may buy a little horizontal progress with height (w_z 10: at most about 1 cm)
    z = log["x_ee_m"][:, 2]
    assert np.min(z - z[0]) > -0.005
    assert np.max(z - z[0]) < 0.02
    # and where it stopped the arm could still carry the rated lean within 0.9 tau_lim
    assert m["max_torque_ratio"] < 0.9


def test_the_load_envelope_rows_are_the_static_torque_with_the_rated_load_and_hold_a_broken_row(
    robot,
):
    from wmm_qp.control.configuration import Configuration, Kinematics
    from wmm_qp.control.constraints import LoadEnvelope

    env = LoadEnvelope(robot)
    assert env.load_n == robot.params.rated_support_load_n > 0
    kin = Kinematics(robot)
    lim = 0.9 * np.asarray(robot.params.tau_lim_nm)
    # q_feae carries the rated 50 N (0.84 tau_lim), not 70 N; q0 not even 50 N (1.46)
    cases = (("q_feae", (5.0, -3.0, -10.0), False), ("q_feae", (0.0, 0.0, -70.0), True),
             ("q0", (0.0, 0.0, 0.0), True))  # fmt: skip
    for name, f, beyond in cases:
        q = robot.params.configuration(name)
        state = Configuration(kin, q, f_ext_world_n=np.asarray(f, float))
        ineq = env.compute(state, 0.01)
        # the same torque from the model's own gravity and Jacobian at the enveloping force
        f_env = np.array([f[0], f[1], min(f[2], -env.load_n)])
        tau = (kin.gravity(q) - state.J[:3].T @ f_env)[3:]
        np.testing.assert_allclose(ineq.h, np.maximum(np.r_[lim - tau, lim + tau], 0.0), atol=1e-9)
        broken = np.abs(tau) > lim
        assert broken.any() == beyond
        assert np.all(ineq.h >= 0.0)  # a broken row is held at 0: no worse, no recovery


def test_the_joint_acceleration_box_is_about_the_previous_command_within_the_speed_limits(robot):
    from types import SimpleNamespace

    from wmm_qp.control.constraints import JointAccelerationLimit

    c = JointAccelerationLimit(robot)
    step = np.asarray(robot.params.ddq_max_rad_s2) * 0.01
    dq_max = np.asarray(robot.params.dq_max_rad_s)
    rng = np.random.default_rng(3)
    for _ in range(50):
        dq_prev = rng.normal(0.0, 2.0, robot.nq)  # some beyond the speed limits (eq. 2)
        box = c.compute(SimpleNamespace(dq=dq_prev), 0.01)
        centre = np.clip(dq_prev[3:], -dq_max, dq_max)
        np.testing.assert_allclose(box.lb[3:], centre - step)
        np.testing.assert_allclose(box.ub[3:], centre + step)
        assert np.all(np.isinf(box.lb[:3])) and np.all(np.isinf(box.ub[:3]))


def test_a_hold_under_a_load_beyond_the_arm_brings_the_arm_to_rest(tmp_path):
    # 100 N down with 20 N forward: twice the rated lean, beyond what the arm carries at
    # q_feae (1.35 tau_lim); the watchdog or the estimate check holds the robot. Braked at
    # the stale state of the last tick that moved, the joints ran on at their speed
    # limits for the whole hold and into their stops.
    path = tmp_path / "overload.toml"
    text = _TASK.split("[[obstacles]]")[0].format(duration=8.0)
    text += """
[[forces]]
start_s = 2.0
end_s = 8.0
ramp_s = 1.0
kind = "user"
force_world_n = [20.0, 0.0, -100.0]
"""
    path.write_text(textwrap.dedent(text))
    log = run_task(load_task(path)).log
    held = np.isin(log["status"], [status_code(s) for s in (FALLBACK, WATCHDOG_HOLD, SAFETY_STOP)])
    assert held[-100:].all()
    assert np.abs(log["dq"][-100:, 3:]).max() < 0.01
