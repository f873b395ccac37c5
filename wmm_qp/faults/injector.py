"""Which injected faults are active at a time, as a bit mask (the ``fault_injected`` column)."""

from __future__ import annotations

from wmm_qp.faults.config import FaultConfig

STALE, NAN, TAU_SPIKE, SOLVER_RAISES, INFEASIBLE, WEAK_JOINT = 1, 2, 4, 8, 16, 32
FAULT_BITS = {
    "stale": STALE,
    "nan": NAN,
    "tau_spike": TAU_SPIKE,
    "solver_raises": SOLVER_RAISES,
    "infeasible": INFEASIBLE,
    "weak_joint": WEAK_JOINT,
}


def _inside(window: tuple, t_s: float) -> bool:
    return bool(window) and window[0] <= t_s < window[1]


class FaultInjector:
    """The fault schedule of a ``[faults]`` table, and the loop's clock for the wrappers.

    ``mask(t_s)`` is the set of faults active at t_s (s). The loop calls ``now(t_s)``
    at the start of each tick, so that wrappers without a clock of their own (the QP
    backend) know the time.
    """

    def __init__(self, cfg: FaultConfig) -> None:
        cfg.validate()
        self.cfg = cfg
        self.t_s = 0.0
        c = cfg
        self._spike = (
            (c.tau_spike_at_s, c.tau_spike_at_s + c.tau_spike_duration_s)
            if c.tau_spike_nm != 0.0
            else ()
        )

    def spike_nm(self, t_s: float | None = None) -> float:
        """The torque-sensor offset at t_s (Nm): the spike's height, times the ramp's
        fraction while it ramps; 0 outside its window."""
        t = self.t_s if t_s is None else t_s
        c = self.cfg
        if not _inside(self._spike, t):
            return 0.0
        if c.tau_spike_ramp_s > 0.0:
            return c.tau_spike_nm * min(1.0, (t - c.tau_spike_at_s) / c.tau_spike_ramp_s)
        return c.tau_spike_nm

    def now(self, t_s: float) -> None:
        self.t_s = float(t_s)

    def mask(self, t_s: float | None = None) -> int:
        t = self.t_s if t_s is None else t_s
        c = self.cfg
        m = 0
        if _inside(c.stale_s, t):
            m |= STALE
        if _inside(c.nan_s, t):
            m |= NAN
        if _inside(self._spike, t):
            m |= TAU_SPIKE
        if _inside(c.solver_raises_s, t):
            m |= SOLVER_RAISES
        if _inside(c.infeasible_s, t):
            m |= INFEASIBLE
        if _inside(c.weak_joint_s, t):
            m |= WEAK_JOINT
        return m
