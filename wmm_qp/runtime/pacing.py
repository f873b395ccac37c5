"""Real-time pacing: a tick hook that holds the loop back to wall-clock speed, so that a
person watches (or pushes) the run as it happens. A tick that took longer than its period
is not made up for later (no burst after a slow tick): the clock restarts from it."""

from __future__ import annotations

import time


class RealTimePacer:
    """``pacer(i, log)`` after tick ``i``: sleeps until ``(i + 1) * dt_s`` of wall time
    has passed since the first tick (times ``speed``: 2 runs twice as fast)."""

    def __init__(self, dt_s: float, speed: float = 1.0) -> None:
        if not dt_s > 0 or not speed > 0:
            raise ValueError(f"dt_s and speed must be > 0, got {dt_s!r}, {speed!r}")
        self.period_s = dt_s / speed
        self._t0: float | None = None
        self._i0 = 0
        self.late_ticks = 0  # ticks that ran behind the wall clock

    def __call__(self, i: int, log=None) -> None:  # noqa: ARG002 - the tick-hook signature
        now = time.monotonic()
        if self._t0 is None:
            self._t0, self._i0 = now, i
            return
        due = self._t0 + (i - self._i0) * self.period_s
        if due > now:
            time.sleep(due - now)
        elif now - due > self.period_s:  # behind by more than a tick: restart the clock
            self.late_ticks += 1
            self._t0, self._i0 = now, i
