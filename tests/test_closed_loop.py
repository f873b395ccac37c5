"""The closed loop on the real MuJoCo plant: guidance speed, payload stiffness, saturation.

Shortened versions of the paper's sec. 4.3 experiments (the full ones are task files)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wmm_qp.runtime.run import run_task
from wmm_qp.sim.forces import ForceSchedule, ForceSegment
from wmm_qp.task import load_task

TASKS = Path(__file__).resolve().parent.parent / "tasks"


def _task(name: str, duration_s: float, *segments: ForceSegment, **overrides):
    task = load_task(TASKS / name)
    return task.with_overrides(duration_s=duration_s, forces=ForceSchedule(segments), **overrides)


@pytest.mark.parametrize("controller", ["hqp", "pinv", "wqp"])
@pytest.mark.parametrize(("axis", "force_n"), [(0, 14.0), (1, 10.9)])
def test_a_steady_horizontal_push_gives_the_speed_force_over_damping_within_1pct(
    axis, force_n, controller
):
    # the task tares its estimate once the arm stands still after FEAE's start-up (about
    # 3 s): the push comes after it. A tare taken while the arm still moved left 0.4 N
    # (hqp) to 1.1 N (pinv) of bias: 3.7% too fast in y, 8% too slow in x.
    f = [0.0, 0.0, 0.0]
    f[axis] = force_n
    task = _task(
        "admittance_feae.toml",
        11.0,
        ForceSegment(3.5, 11.0, tuple(f), ramp_s=0.5),
        controller={"kind": controller},
    )
    m = run_task(task).metrics
    v = m["segments"][0]["steady_velocity_m_s"]
    assert v[axis] == pytest.approx(force_n / 200.0, rel=0.01)
    assert m["nan_commands"] == 0 and m["joint_limit_violations"] == 0


@pytest.mark.parametrize("feae", [True, False])
def test_a_push_below_the_deadband_leaves_the_cane_still(feae):
    # 2.5 N against the 3 N deadband for 10 s: the per-tick deadband let the estimate's
    # noise through in bursts (8 mm of travel with FEAE, 21 mm without)
    task = _task(
        "admittance_feae.toml",
        13.5,
        ForceSegment(3.5, 13.5, (2.5, 0.0, 0.0), ramp_s=0.5),
        feae={"enabled": feae},
    )
    log = run_task(task).log
    x = log["x_ee_m"][:, :2]
    assert np.max(np.linalg.norm(x - x[0], axis=1)) < 1e-3


@pytest.mark.parametrize("controller", ["hqp", "wqp"])
def test_untouched_the_cane_stands_still_with_its_handle_and_heading_kept(controller):
    # wqp's weighted level leaves the end effector a small error on every tick; counted as
    # the bounds' (and so taken out of the admittance's reference) it sank the handle by
    # 32 mm and turned the base by 1.7 rad in a minute with nobody touching the handle
    log = run_task(_task("admittance_feae.toml", 20.0, controller={"kind": controller})).log
    x = log["x_ee_m"]
    assert np.max(np.linalg.norm(x - x[0], axis=1)) < 1e-3
    # after FEAE's start-up (its null-space motion turns the base by about 6 mrad)
    q = log["q"][log["t_s"] >= 5.0]
    assert np.max(np.abs(q[:, 2] - q[0, 2])) < 1e-3
    assert np.max(np.linalg.norm(q[:, :2] - q[0, :2], axis=1)) < 1e-3


def test_a_declared_level_shared_by_the_end_effector_and_feae_holds_the_handle():
    # the end effector's default weight where it shares a level is wqp's (1e4); at 1
    # against FEAE's 1 the level traded it away: the handle sank 24 cm in 30 s untouched
    constraints = ["joint_position", "joint_speed", "wheel_speed", "torque",
                   "acceleration_torque", "wheel_acceleration"]  # fmt: skip
    stack = {"levels": [["ee_velocity", "feae"]], "constraints": constraints}
    log = run_task(_task("admittance_feae.toml", 15.0, stack=stack)).log
    x = log["x_ee_m"]
    assert np.max(np.linalg.norm(x - x[0], axis=1)) < 1e-3


def test_without_feae_a_10n_payload_sinks_the_handle_about_force_over_stiffness():
    # the task tares its estimate over the first second: loads start after it
    task = _task(
        "admittance_no_feae.toml", 9.0, ForceSegment(1.5, 9.0, (0, 0, -10.0), 0.5, "payload")
    )
    m = run_task(task).metrics
    dz = m["segments"][0]["steady_dz_m"]
    assert dz == pytest.approx(-10.0 / 1500.0, rel=0.10)  # paper: 0.69 cm
    assert m["torque_saturation_ticks"] == 0


def test_without_feae_a_30n_payload_saturates_joint_2():
    task = _task(
        "admittance_no_feae.toml", 7.0, ForceSegment(1.5, 7.0, (0, 0, -30.0), 0.5, "payload")
    )
    result = run_task(task)
    saturated = result.log["saturated"]
    assert result.metrics["torque_saturation_ticks"] > 0
    assert saturated[:, 1].sum() > 0  # joint 2, as in the paper's Fig. 11a


@pytest.mark.parametrize("controller", ["hqp", "wqp"])
def test_with_feae_a_31n_payload_gives_the_desired_stiffness_without_saturation(controller):
    task = _task(
        "admittance_feae.toml",
        12.0,
        ForceSegment(3.5, 12.0, (0, 0, -31.0), 0.5, "payload"),
        controller={"kind": controller},
    )
    m = run_task(task).metrics
    assert m["torque_saturation_ticks"] == 0
    assert m["stiffness_z_error_pct"] < 5.0
    assert m["segments"][0]["steady_dz_m"] == pytest.approx(-31.0 / 1500.0, rel=0.07)


def test_a_30n_payload_from_q0_stays_within_torque_limits_with_hqp_but_not_pinv():
    task = load_task(TASKS / "payload_30n_from_q0.toml").with_overrides(duration_s=10.0)
    hqp = run_task(task).metrics
    pinv = run_task(task.with_overrides(controller={"kind": "pinv"})).metrics
    assert hqp["torque_saturation_ticks"] == 0
    assert hqp["max_torque_ratio"] < 1.0
    assert pinv["torque_saturation_ticks"] > 0
    assert np.isfinite(hqp["ee_drift_max_m"])


@pytest.mark.parametrize("rated_load_n", [30.0, 0.0])
def test_a_rated_load_readies_the_arm_from_q0_so_a_quick_28n_payload_does_not_saturate(
    robot, rated_load_n
):
    # the campaign's settings: 28 N ramped in over 0.3 s after the 2.5 s start-up
    base = load_task(TASKS / "campaign.toml")
    load = ForceSchedule([ForceSegment(2.5, 5.0, (0.0, 0.0, -28.0), ramp_s=0.3, kind="payload")])
    task = base.with_overrides(
        q0=robot.params.configuration("q0"),
        duration_s=4.0,
        forces=load,
        stack={
            "torque_headroom": {"rated_load_n": rated_load_n},
            "acceleration_torque": {"margin": 0.8},
        },
    )
    m = run_task(task, robot=robot).metrics
    if rated_load_n:
        assert m["torque_saturation_ticks"] == 0 and m["max_torque_ratio"] < 0.95
    else:  # the estimate alone: the arm starts folding only as the load arrives
        assert m["torque_saturation_ticks"] > 0
