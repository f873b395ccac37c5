"""The closed loop's response to sine pushes matches the admittance 1 / (M_d s + B_d)
from the estimate to the end-effector velocity, with the observer's lag on top from the
true force (the real MuJoCo plant, observer and hqp)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from wmm_qp.records.frequency_response import admittance_response
from wmm_qp.runtime.run import run_task
from wmm_qp.sim.forces import ForceSchedule, ForceSegment
from wmm_qp.task import load_task

TASKS = Path(__file__).resolve().parent.parent / "tasks"


@pytest.fixture(scope="module")
def responses(robot):
    """The shipped frequency-response task shortened: 0.5 Hz for 2 periods, 1 Hz for 3."""
    task = load_task(TASKS / "frequency_response.toml")
    sines = [
        ForceSegment(1.5, 8.5, (20.0, 0.0, 0.0), ramp_s=0.5, shape="sine", frequency_hz=0.5),
        ForceSegment(9.0, 15.0, (20.0, 0.0, 0.0), ramp_s=0.5, shape="sine", frequency_hz=1.0),
    ]
    task = task.with_overrides(duration_s=15.2, forces=ForceSchedule(sines))
    segments = run_task(task, robot=robot).metrics["segments"]
    return task, [s["response"] for s in segments]


def test_sine_pushes_have_their_amplitude_and_whole_periods(responses):
    _, (slow, fast) = responses
    assert slow["window_s"] == pytest.approx([4.0, 8.0])
    assert fast["window_s"] == pytest.approx([11.5, 14.5])
    for r in (slow, fast):
        assert r["force_amplitude_n"] == pytest.approx(20.0, rel=0.01)


def test_from_the_estimate_the_velocity_follows_the_admittance_model(responses):
    task, rs = responses
    for r in rs:
        gain, phase = admittance_response(task.admittance.M_d[0], task.admittance.B_d[0],
                                          r["frequency_hz"])  # fmt: skip
        # the robot's tracking of the admittance's motion adds up to 5.5% and 4.4 degrees
        # at 1 Hz, the discretisation up to -1% and +1.6 degrees
        assert r["gain_est_m_s_per_n"] == pytest.approx(gain, rel=0.08), r
        assert r["phase_est_deg"] == pytest.approx(phase, abs=4.0), r


def test_from_the_true_force_the_observer_adds_its_first_order_lag(responses):
    task, rs = responses
    pole = task.observer.pole_1_s
    for r in rs:
        lag = math.degrees(math.atan(2 * math.pi * r["frequency_hz"] / pole))  # 8.9 at 0.5 Hz
        assert -r["observer_phase_deg"] == pytest.approx(lag, abs=3.0), r
        # the base is driven and the arm on it feels its accelerations, which the
        # observer (the base at rest, Assumption 1) reads as a pull at the handle: the
        # push reads 2% short at 0.5 Hz, 5% at 1 Hz (within 1% with the kinematic base)
        assert 0.93 < r["observer_gain"] < 1.03, r
        assert r["phase_deg"] == pytest.approx(r["phase_est_deg"] + r["observer_phase_deg"])
