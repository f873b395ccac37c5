"""The safety stops said aloud: a tick hook that prints one line on stderr when the
estimate check stops the robot (what tripped, on which joint or axis, the figure and its
limit) and one when it lets the robot go again; and, at a blind start, that the arm bends
out first (the robot moves before anyone pushes it)."""

from __future__ import annotations

from collections.abc import Callable

from wmm_qp.records.runlog import RunLog
from wmm_qp.runtime.estimate_check import describe_trip


class SafetyStopLines:
    """``hook(i, log)`` after every tick: the stops the loop added to ``log.meta`` since
    the last call, each in one line through ``say`` (the progress bar's console, or
    stderr)."""

    def __init__(self, say: Callable[[str], None]) -> None:
        self.say = say
        self._said = 0  # stops announced
        self._released = 0  # stops whose release was announced
        self._start_said = False

    def __call__(self, i: int, log: RunLog) -> None:  # noqa: ARG002 - the hook's signature
        if not self._start_said:
            self._start_said = True
            ready_s = log.meta.get("ready_move_s")
            if ready_s:
                self.say(f"start: the arm is straight, where its joints feel neither a sideways"
                         f" push nor a payload; it bends out first ({ready_s:.1f} s, the handle"
                         f" goes down), then follows")  # fmt: skip
        stops = log.meta.get("safety_stops")
        if not stops:
            return
        while self._said < len(stops):
            self.say(describe_trip(stops[self._said]))
            self._said += 1
        while self._released < len(stops) and stops[self._released]["released_s"] is not None:
            s = stops[self._released]
            self.say(f"safety stop released at t = {s['released_s']:.3f} s (held"
                     f" {s['released_s'] - s['t_s']:.2f} s): the robot follows again")  # fmt: skip
            self._released += 1
