"""A plant wrapper whose sensors fail on schedule (stale, NaN, a torque spike), and whose
servo may weaken (a weak joint)."""

from __future__ import annotations

import numpy as np

from wmm_qp.faults.injector import NAN, STALE, TAU_SPIKE, WEAK_JOINT, FaultInjector
from wmm_qp.robot.interface import SensorReading
from wmm_qp.sim.plant import Plant, PlantTruth


class FaultyPlant(Plant):
    """``inner`` with corrupted readings; commands, physics and truth are untouched but
    for a weak joint.

    read() at the injector's time t (s; the loop sets it each tick with ``now``):

    - stale: the last reading returned before the window, again (same t_s and values;
      the first reading of the run if the window starts at 0);
    - NaN: q, dq and tau_m of the arm joints are NaN (the base odometry too: q, dq);
    - torque spike: tau_m[j - 1] += tau_spike_nm (Nm), ramped in over tau_spike_ramp_s.

    step(), in the weak-joint window: the servo of ``weak_joint`` saturates at
    ``weak_torque_fraction`` of its limit (``inner.set_torque_limit_nm``).
    """

    def __init__(self, inner: Plant, injector: FaultInjector) -> None:
        self.inner = inner
        self.injector = injector
        cfg = injector.cfg
        self._spike_joint = cfg.tau_spike_joint - 1
        self._last: SensorReading | None = None
        self._frozen: SensorReading | None = None
        self._weak = False
        self._tau_lim_nm = None  # the inner plant's own limit, while a weak joint lowers it

    @property
    def period_s(self) -> float:  # type: ignore[override]
        return self.inner.period_s

    @property
    def saturation_ticks(self) -> np.ndarray:  # type: ignore[override]
        return self.inner.saturation_ticks

    def reset(self, q0: np.ndarray) -> None:
        self.inner.reset(q0)
        self._last = self._frozen = None

    def read(self) -> SensorReading:
        r = self.inner.read()
        mask = self.injector.mask()  # the loop's clock: the plant's own moves with the jitter
        if mask & STALE:
            if self._frozen is None:
                self._frozen = self._last if self._last is not None else r
            return self._frozen
        self._frozen = None
        if mask & NAN:
            q, dq = r.q.copy(), r.dq.copy()
            q[:] = np.nan
            dq[:] = np.nan
            r = SensorReading(r.t_s, q, dq, np.full_like(r.tau_m_nm, np.nan))
        elif mask & TAU_SPIKE:
            tau = r.tau_m_nm.copy()
            tau[self._spike_joint] += self.injector.spike_nm()
            r = SensorReading(r.t_s, r.q, r.dq, tau)
        self._last = r
        return r

    def command(self, u: np.ndarray) -> None:
        self.inner.command(u)

    def step(self) -> None:
        weak = bool(self.injector.mask() & WEAK_JOINT)
        if weak != self._weak:
            if weak:
                self._tau_lim_nm = self.inner.tau_lim_nm.copy()
                lim = self._tau_lim_nm.copy()
                lim[self.injector.cfg.weak_joint - 1] *= self.injector.cfg.weak_torque_fraction
            else:
                lim = self._tau_lim_nm
            self.inner.set_torque_limit_nm(lim)
            self._weak = weak
        self.inner.step()

    def truth(self) -> PlantTruth:
        return self.inner.truth()
