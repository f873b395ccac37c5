"""A plant that replays recorded sensor readings: the loop's tick runs on them exactly as
on the robot they came from, whatever it commands (open loop). For benchmarks (every
candidate sees the same readings, so the same references and force estimates) and for
running another controller over a recorded run."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from wmm_qp.robot.interface import SensorReading
from wmm_qp.sim.plant import Plant, PlantTruth


class ReplayPlant(Plant):
    """``readings`` (and, optionally, the ``truths`` recorded with them) in order; after
    the last one the replay starts again from the first (with its time stamps shifted,
    so that they keep increasing)."""

    def __init__(
        self, readings: Sequence[SensorReading], truths: Sequence[PlantTruth] | None = None
    ) -> None:
        if not readings:
            raise ValueError("a replay needs at least one reading")
        if truths is not None and len(truths) != len(readings):
            raise ValueError("truths must match the readings one for one")
        self.readings, self.truths = list(readings), truths
        span = readings[-1].t_s - readings[0].t_s
        # the readings' mean spacing (s): the period they were taken at
        self.period_s = span / (len(readings) - 1) if len(readings) > 1 else 1.0
        self._lap_s = span + self.period_s
        n_arm = readings[0].tau_m_nm.size
        self.saturation_ticks = np.zeros(n_arm, dtype=int)
        self.reset(readings[0].q)

    def reset(self, q0: np.ndarray) -> None:  # noqa: ARG002 - the replay decides q
        self.k = 0
        self.u = None

    def read(self) -> SensorReading:
        n = len(self.readings)
        r = self.readings[self.k % n]
        lap = self.k // n
        return r if lap == 0 else SensorReading(r.t_s + lap * self._lap_s, r.q, r.dq, r.tau_m_nm)

    def command(self, u: np.ndarray) -> None:
        self.u = u

    def step(self) -> None:
        self.k += 1

    def truth(self) -> PlantTruth:
        r = self.read()
        if self.truths is not None:
            return self.truths[self.k % len(self.readings)]
        nan3, nan7 = np.full(3, np.nan), np.full(r.tau_m_nm.size, np.nan)
        return PlantTruth(r.t_s, r.q, r.dq, nan3, nan3, nan7, nan7)
