"""The loop's check of every sensor reading, before anything uses it.

A reading is refused when it is

- not finite (a NaN or inf anywhere in q, dq, tau_m): code ``NONFINITE``;
- stale: its time stamp did not advance past the last reading accepted: ``STALE``;
- implausible: a measured joint torque beyond ``TAU_PLAUSIBLE`` x tau_lim. The
  actuators saturate at tau_lim and the sensor noise is a tenth of a Nm, so such a value
  is a sensor fault, not a load: ``IMPLAUSIBLE``.

A refused reading reaches neither the observer nor the controller (so neither ever sees a
NaN). What the loop does then is in :mod:`wmm_qp.loop`: it holds still (zero velocity
command) until a good reading comes. A torque spike below the plausibility bound is not
detectable from one reading; it passes into the observer, and the admittance's inertia
(M_d, 100 kg) turns a one-tick spike into a millimetre-per-second velocity.
"""

from __future__ import annotations

import math

import numpy as np

from wmm_qp.plant.interface import SensorReading

NONFINITE, STALE, IMPLAUSIBLE = 1, 2, 4
CONTROLLER_RAISED = 8  # not a reading check: the loop's bit when controller.step raised
TAU_PLAUSIBLE = 1.25  # x tau_lim


class SensorGuard:
    """``check(r)`` -> 0 (accept) or the reason bit; a few microseconds per reading."""

    def __init__(self, tau_lim_nm: np.ndarray) -> None:
        self.tau_max_nm = TAU_PLAUSIBLE * np.asarray(tau_lim_nm, dtype=float)
        self.t_last_s = -math.inf
        self.refused = {NONFINITE: 0, STALE: 0, IMPLAUSIBLE: 0}

    def check(self, r: SensorReading) -> int:
        # one sum per array: NaN and inf both make it non-finite, and it is cheaper than
        # np.isfinite(...).all() on arrays this small
        if not (
            math.isfinite(r.t_s)
            and math.isfinite(r.q.sum())
            and math.isfinite(r.dq.sum())
            and math.isfinite(r.tau_m_nm.sum())
        ):
            code = NONFINITE
        elif r.t_s <= self.t_last_s:
            code = STALE
        elif np.any(np.abs(r.tau_m_nm) > self.tau_max_nm):
            code = IMPLAUSIBLE
        else:
            self.t_last_s = r.t_s
            return 0
        self.refused[code] += 1
        return code
