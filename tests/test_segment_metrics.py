"""Per-segment metrics: each window of a segment's hold with one combination of forces,
the steady numbers from where the segment acts alone (or the mixture named), and the
gain and phase of a sine push."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmm_qp.records.frequency_response import admittance_response
from wmm_qp.records.metrics import fit_stiffness_z, segment_summaries
from wmm_qp.records.runlog import RunLog
from wmm_qp.sim.forces import ForceSchedule, ForceSegment

DT = 0.01


def _log(segments: list[ForceSegment], duration_s: float, velocity, f_est=None) -> RunLog:
    """A run log whose end effector moves at ``velocity(t)`` (m/s, integrated) under the
    segments' true force."""
    n = int(round(duration_s / DT))
    sched = ForceSchedule(segments)
    meta = {"forces": [s.as_table() for s in segments], "control_dt_s": DT, "observer": "ndob"}
    log = RunLog(capacity=n, meta=meta)
    x = np.array([0.0, 0.0, 0.8])
    for i in range(n):
        t = i * DT
        log.data["t_s"][i] = t
        log.data["x_ee_m"][i] = x
        f = sched.force_at(t)
        log.data["f_true_world_n"][i] = f
        log.data["f_est_world_n"][i] = f if f_est is None else f_est(t)
        log.commit()
        x = x + DT * np.asarray(velocity(t), dtype=float)
    return log


LEAD = ForceSegment(2.0, 18.0, (14.0, 0.0, 0.0), ramp_s=1.0)
STUMBLE = ForceSegment(8.0, 10.4, (25.0, 0.0, -50.0), ramp_s=0.2)


def _lead_then_sideways(t: float):
    # 7 cm/s forward under the lead alone; sideways while the second force acts
    return (0.0, 0.05, 0.0) if 8.0 <= t < 10.4 else (0.07 if t >= 3.0 else 0.0, 0.0, 0.0)


def test_a_segments_steady_velocity_comes_from_where_it_acts_alone():
    lead, stumble = segment_summaries(_log([LEAD, STUMBLE], 20.0, _lead_then_sideways))
    # the lead's hold is 3-17 s; the stumble acts within it from 8 to 10.4 s: the longest
    # piece with the lead alone is 10.4-17 s, its last half measured
    assert lead["steady_window_s"] == pytest.approx([13.7, 17.0])
    assert lead["steady_with"] == []
    np.testing.assert_allclose(lead["steady_velocity_m_s"], [0.07, 0.0, 0.0], atol=1e-9)
    # the stumble never acts alone: its numbers are of the mixture, which is named
    assert stumble["steady_with"] == [0]
    assert stumble["steady_window_s"] == pytest.approx([9.2, 10.2])
    np.testing.assert_allclose(stumble["steady_velocity_m_s"], [0.0, 0.05, 0.0], atol=1e-9)


def test_a_moment_alone_gives_way_to_a_long_window_with_the_mixture_named():
    payload = ForceSegment(2.0, 20.0, (0.0, 0.0, -30.0), ramp_s=0.5, kind="payload")
    push = ForceSegment(2.6, 19.4, (10.0, 0.0, 0.0), ramp_s=0.4)  # alone 0.1 s at each end
    s = segment_summaries(_log([payload, push], 21.0, lambda t: (0.05, 0.0, 0.0)))[0]
    assert [w["with"] for w in s["windows"]] == [[], [1], [1], [1], []]
    assert s["steady_with"] == [1]
    assert s["steady_window_s"] == pytest.approx([11.0, 19.0])


def test_every_window_of_a_hold_names_the_forces_acting_there():
    lead = segment_summaries(_log([LEAD, STUMBLE], 20.0, _lead_then_sideways))[0]
    got = [(w["window_s"], w["with"], w["constant"], w["force_world_n"]) for w in lead["windows"]]
    want = [
        ([3.0, 8.0], [], True, [14.0, 0.0, 0.0]),
        ([8.0, 8.2], [1], False, None),  # the stumble ramping in
        ([8.2, 10.2], [1], True, [39.0, 0.0, -50.0]),
        ([10.2, 10.4], [1], False, None),
        ([10.4, 17.0], [], True, [14.0, 0.0, 0.0]),
    ]
    assert len(got) == len(want)
    for (w, with_, const, f), (w2, with2, const2, f2) in zip(got, want, strict=True):
        assert w == pytest.approx(w2) and with_ == with2 and const == const2
        assert f == (None if f2 is None else pytest.approx(f2))
    mixed = lead["windows"][2]
    np.testing.assert_allclose(mixed["steady_velocity_m_s"], [0.0, 0.05, 0.0], atol=1e-9)
    assert lead["windows"][1]["steady_velocity_m_s"] is None  # no steady state while ramping


def test_a_segment_alone_keeps_the_last_half_of_its_hold():
    (lead,) = segment_summaries(_log([LEAD], 20.0, _lead_then_sideways))
    assert lead["steady_window_s"] == pytest.approx([10.0, 17.0])
    assert [w["window_s"] for w in lead["windows"]] == [[3.0, 17.0]]


def test_the_stiffness_fit_uses_a_payloads_window_without_other_forces():
    payload = ForceSegment(2.0, 20.0, (0.0, 0.0, -30.0), ramp_s=0.5, kind="payload")
    push = ForceSegment(12.0, 19.0, (0.0, 0.0, -20.0), ramp_s=0.5)

    def sink(t: float):  # 2 cm under the payload (K = 1500 N/m) in 1 s, then 1 cm more
        return (0.0, 0.0, -0.02 if 2.5 <= t < 3.5 else -0.01 if 12.5 <= t < 13.5 else 0.0)

    k = fit_stiffness_z(_log([payload, push], 20.0, sink))
    assert k == pytest.approx(1500.0, rel=1e-6)


def test_a_sine_segments_gain_and_phase_are_measured():
    f_hz, gain, phase = 0.5, 2.7e-3, math.radians(-57.5)
    w = 2 * math.pi * f_hz
    seg = ForceSegment(1.0, 12.0, (0.0, 20.0, 0.0), ramp_s=1.0, shape="sine", frequency_hz=f_hz)

    def velocity(t: float):  # the steady response to 20 sin(w (t - 1)), and a drift
        return (0.0, gain * 20.0 * math.sin(w * (t - 1.0) + phase) + 0.003, 0.0)

    def f_est(t: float):  # the estimate: 90% of the force, 10 degrees late
        return np.array([0.0, 18.0 * math.sin(w * (t - 1.0) - math.radians(10.0)), 0.0])

    (s,) = segment_summaries(_log([seg], 13.0, velocity, f_est))
    r = s["response"]
    assert r["window_s"] == pytest.approx([5.0, 11.0])  # 3 whole periods after settling
    assert r["force_amplitude_n"] == pytest.approx(20.0, rel=1e-6)
    # the velocity is integrated by Euler steps: half a tick late
    late = math.degrees(w * DT / 2)
    assert r["gain_m_s_per_n"] == pytest.approx(gain, rel=1e-3)
    assert r["phase_deg"] == pytest.approx(math.degrees(phase) - late, abs=0.05)
    assert r["observer_gain"] == pytest.approx(0.9, rel=1e-6)
    assert r["observer_phase_deg"] == pytest.approx(-10.0, abs=1e-6)
    assert r["phase_est_deg"] == pytest.approx(math.degrees(phase) - late + 10.0, abs=0.05)


def test_the_admittance_model_is_one_over_m_s_plus_b():
    gain, phase = admittance_response(100.0, 200.0, 0.5)
    assert gain == pytest.approx(1.0 / math.hypot(200.0, 100.0 * math.pi))
    assert phase == pytest.approx(-math.degrees(math.atan(100.0 * math.pi / 200.0)))
