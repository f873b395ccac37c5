"""The loop's check of every sensor reading, before anything uses it.

A reading is refused when it is

- not finite (a NaN or inf anywhere in q, dq, tau_m): code ``NONFINITE``;
- stale: its time stamp did not advance past the last reading accepted: ``STALE``;
- implausible: a measured joint torque beyond ``TAU_PLAUSIBLE`` x tau_lim. The
  actuators saturate at tau_lim and the sensor noise is a tenth of a Nm, so such a value
  is a sensor fault, not a load: ``IMPLAUSIBLE``.

A refused reading reaches neither the observer nor the controller (so neither ever sees a
NaN). What the loop does then is in :mod:`wmm_qp.runtime.run`: it holds still (zero velocity
command) until a good reading comes. A torque spike below the plausibility bound is not
detectable from one reading; it passes into the observer, and the admittance's inertia
(M_d, 100 kg) turns a one-tick spike into a millimetre-per-second velocity.

The observer's estimate is checked too (``check_estimate``): a force beyond
``F_EST_PLAUSIBLE_N`` in norm (or not finite), and every estimate for
``ESTIMATE_HOLDOFF_S`` after one, is withheld from the admittance, which gets zero force
(the handle holds its pose); the controller still runs. Near the stretched-arm
singularity the observer's force map is damped (estimation/base.py), so its estimate
stays near the sensed force there; this check is what is left for an estimate that goes
wrong anyway (a diverging observer, a model far from the robot).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from wmm_qp.compiled import V, kernel
from wmm_qp.robot.interface import SensorReading

NONFINITE, STALE, IMPLAUSIBLE = 1, 2, 4
CONTROLLER_RAISED = 8  # not a reading check: the loop's bit when controller.step raised
FORCE_IMPLAUSIBLE = 16  # the observer's estimate, not the reading
OBSERVER_RAISED = 32  # the observer's update raised (with FORCE_IMPLAUSIBLE: withheld)
ESTIMATE_HELD = 64  # the estimate check (runtime/estimate_check.py) holds the robot
TAU_PLAUSIBLE = 1.25  # x tau_lim
# Twice the largest user force the campaign and the tests push with (200 N). (Undamped, the
# force map pinv(J_m^T) made 10^3..10^4 N of sensor noise at the stretched arm.)
F_EST_PLAUSIBLE_N = 400.0
# After an implausible estimate the next ones are withheld for this long (s): close to
# the singularity the estimate swings through plausible values between implausible ones.
ESTIMATE_HOLDOFF_S = 0.5


class SensorGuard:
    """``check(r)`` -> 0 (accept) or the reason bit; a few microseconds per reading."""

    def __init__(self, tau_lim_nm: np.ndarray) -> None:
        self.tau_max_nm = TAU_PLAUSIBLE * np.asarray(tau_lim_nm, dtype=float)
        self._f_max2 = F_EST_PLAUSIBLE_N**2
        self.t_last_s = -math.inf
        self.t_implausible_s = -math.inf
        self.refused = {NONFINITE: 0, STALE: 0, IMPLAUSIBLE: 0, FORCE_IMPLAUSIBLE: 0}

    def check(self, r: SensorReading) -> int:
        # the arrays' tests in one compiled call (they were seven numpy calls)
        arrays = _reading_code(r.q, r.dq, r.tau_m_nm, self.tau_max_nm)
        if arrays == NONFINITE or not math.isfinite(r.t_s):
            code = NONFINITE
        elif r.t_s <= self.t_last_s:
            code = STALE
        elif arrays == IMPLAUSIBLE:
            code = IMPLAUSIBLE
        else:
            self.t_last_s = r.t_s
            return 0
        self.refused[code] += 1
        return code

    def check_estimate(self, f_world_n: np.ndarray, t_s: float) -> int:
        """0, or FORCE_IMPLAUSIBLE for a force estimate (N) whose norm is beyond
        F_EST_PLAUSIBLE_N, or within ESTIMATE_HOLDOFF_S (s) of one that was."""
        if not f_world_n @ f_world_n <= self._f_max2:  # NaN lands here too
            self.t_implausible_s = t_s
        elif t_s - self.t_implausible_s >= ESTIMATE_HOLDOFF_S:
            return 0
        self.refused[FORCE_IMPLAUSIBLE] += 1
        return FORCE_IMPLAUSIBLE


@numba.njit(cache=True)
def _all_finite(a):  # pragma: no cover - compiled
    for x in a.flat:
        if not np.isfinite(x):
            return False
    return True


@kernel((V, V, V, V))
def _reading_code(q, dq, tau_m, tau_max):  # pragma: no cover - compiled
    """NONFINITE if q, dq or tau_m holds a NaN or inf, else IMPLAUSIBLE if some
    |tau_m_j| > tau_max_j, else 0."""
    if not (_all_finite(q) and _all_finite(dq) and _all_finite(tau_m)):
        return NONFINITE
    for j in range(tau_m.size):
        if abs(tau_m[j]) > tau_max[j]:
            return IMPLAUSIBLE
    return 0
