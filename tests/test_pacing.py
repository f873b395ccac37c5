"""Real-time pacing (--realtime): a tick that ran late is not made up for by a burst."""

from __future__ import annotations

import time

import pytest

from wmm_qp.runtime.pacing import RealTimePacer


def test_a_tick_far_behind_the_clock_restarts_it_instead_of_bursting():
    pacer = RealTimePacer(dt_s=0.2)
    pacer(0)
    time.sleep(1.0)  # five periods late
    pacer(1)
    assert pacer.late_ticks == 1
    pacer(2)  # paced from the restart: on time again
    assert pacer.late_ticks == 1


@pytest.mark.parametrize(("dt", "speed"), [(0.0, 1.0), (0.01, 0.0), (-1.0, 1.0)])
def test_pacing_needs_a_positive_period_and_speed(dt, speed):
    with pytest.raises(ValueError, match="> 0"):
        RealTimePacer(dt, speed)
