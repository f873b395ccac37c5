"""Support mode: a supervisor over the admittance that catches a user who stumbles.

A stumble loads the handle suddenly, downward and with a horizontal component (the user
falls onto the cane and forward). The compliant horizontal admittance would follow that
push at F / B_d; the support mode instead holds the handle where the stumble began:

- **trigger**, on the force estimate, either of

  - *sudden* (a stumble; all at once): the downward load is at least ``trigger_down_n``,
    the horizontal load at least ``trigger_horizontal_n``, and the downward load rose by
    at least ``trigger_rise_n`` within the last ``rise_window_s``;
  - *sustained* (a fall onto the cane, however slowly it comes): the downward load
    averaged over the last ``sustained_s`` is at least ``rated_lean_n``, the heaviest
    lean the cane is rated for (below the arm's rated support load, so that the mode is
    on before the load passes what the arm can carry; docs/design.md, section 9): its
    size and how long it lasts, whatever its rise or its direction in the plane. The
    mean triggers sustained_s / 2 after a ramp crosses rated_lean_n; a spike of peak P
    only if it lasts longer than sustained_s rated_lean_n / P (a jolt is not a fall);

  never while a joint's measured torque is at its limit (a saturated joint carries a
  torque the observer cannot see, so the estimate is not the handle's force then: a
  controller that overloads the arm is not a stumble);
- **on**: the horizontal axes become a stiff, damped spring about the admittance offset
  where it triggered, M_d ddx + B_s dx + K_s (x - x_anchor) = F with K_s =
  ``stiffness_n_m`` and B_s = 2 zeta sqrt(K_s M_d) (``damping_ratio`` zeta); the vertical
  axis keeps its admittance (it carries the weight). The stack's wheel-acceleration
  bound makes the base brake within its limits;
- **release**: once the downward load has stayed below ``release_down_n`` for
  ``release_hold_s``, the compliant admittance takes over from the state the spring left
  (position and velocity continuous: no jump in the command).
"""

from __future__ import annotations

import math

import numpy as np

from wmm_qp.control.admittance import AdmittanceFilter, AdmittanceState
from wmm_qp.control.admittance_config import AdmittanceConfig
from wmm_qp.control.support_config import SupportConfig

_SATURATED = 0.98  # of tau_lim: a measured torque this high is taken as saturated


class SupportMode:
    """The mode's state machine and its stiff horizontal admittance (module docstring).

    ``observe(f, t)`` once per tick with the force estimate; ``next(state, f)`` is the
    admittance step to use (the compliant one while off)."""

    def __init__(
        self,
        cfg: SupportConfig,
        admittance: AdmittanceConfig,
        dt_s: float,
        tau_lim_nm: np.ndarray | None = None,
    ) -> None:
        cfg.validate()
        self.cfg, self.dt_s = cfg, float(dt_s)
        self._tau_near_lim = None if tau_lim_nm is None else _SATURATED * np.asarray(tau_lim_nm)
        self.compliant = AdmittanceFilter(admittance, dt_s)
        M = np.asarray(admittance.M_d, dtype=float)
        B = np.asarray(admittance.B_d, dtype=float).copy()
        K = np.asarray(admittance.K_d, dtype=float).copy()
        K[:2] = cfg.stiffness_n_m
        B[:2] = 2.0 * cfg.damping_ratio * np.sqrt(cfg.stiffness_n_m * M[:2])
        stiff = AdmittanceConfig(M_d=tuple(M), B_d=tuple(B), K_d=tuple(K))
        self.stiff = AdmittanceFilter(stiff, dt_s)
        self._window = max(1, int(round(cfg.rise_window_s / self.dt_s)) + 1)
        self._sustained = max(1, int(round(cfg.sustained_s / self.dt_s)))
        self.reset()

    def reset(self) -> None:
        self.on = False
        self.triggers = 0
        self.anchor = np.zeros(3)  # the admittance offset held (horizontal; z: 0)
        self._down = np.full(self._window, np.nan)  # the recent downward loads, a ring
        self._k = 0
        self._lean = np.full(self._sustained, np.nan)  # the last sustained_s of it, a ring
        self._j = 0
        self._calm_s = 0.0

    def observe(self, f_world_n: np.ndarray | None, state: AdmittanceState, tau_m_nm=None) -> bool:
        """Advance the state machine with this tick's estimate (None: no estimate, the
        mode keeps its state); whether the mode is on. ``state``: the admittance's state
        now (where the handle is held if the mode triggers); ``tau_m_nm``: the measured
        joint torques (no trigger while one is at its limit)."""
        if f_world_n is None or not np.isfinite(f_world_n).all():
            return self.on
        cfg = self.cfg
        down = -float(f_world_n[2])
        oldest = self._down[self._k]  # the load rise_window_s ago (NaN early on)
        self._down[self._k] = down
        self._k = (self._k + 1) % self._window
        self._lean[self._j] = down
        self._j = (self._j + 1) % self._sustained
        if self.on:
            self._calm_s = self._calm_s + self.dt_s if down < cfg.release_down_n else 0.0
            if self._calm_s >= cfg.release_hold_s:
                self.on = False
            return self.on
        if not (self._sudden(f_world_n, down, oldest) or self._lean.mean() >= cfg.rated_lean_n):
            return False  # (a NaN mean, the ring not yet full, is below)
        if self._tau_near_lim is not None and tau_m_nm is not None:
            if (np.abs(tau_m_nm) >= self._tau_near_lim).any():
                return False
        self.on, self._calm_s = True, 0.0
        self.triggers += 1
        self.reanchor(state)
        return True

    def reanchor(self, state: AdmittanceState) -> None:
        """Hold the handle about ``state``'s offset from now on (the loop's admittance
        taken up from where the handle is, after a hold): no spring back to the old anchor."""
        self.anchor = np.array([state.x_e_m[0], state.x_e_m[1], 0.0])

    def _sudden(self, f_world_n: np.ndarray, down: float, oldest: float) -> bool:
        """The stumble's test: heavy, with a push, and risen by trigger_rise_n within
        rise_window_s (``oldest``: the load that long ago, NaN early on)."""
        cfg = self.cfg
        if down < cfg.trigger_down_n or math.hypot(f_world_n[0], f_world_n[1]) < (
            cfg.trigger_horizontal_n
        ):
            return False
        lowest = np.nanmin(self._down) if np.isfinite(oldest) else np.nan
        return bool(down - lowest >= cfg.trigger_rise_n)

    def next(self, state: AdmittanceState, f_world_n: np.ndarray) -> AdmittanceState:
        """The admittance's next state: the compliant filter while off; while on, the stiff
        one about the anchor."""
        if not self.on:
            return self.compliant.next(state, f_world_n)
        a = self.anchor
        held = self.stiff.next(AdmittanceState(state.x_e_m - a, state.dx_e_m_s), f_world_n)
        return AdmittanceState(held.x_e_m + a, held.dx_e_m_s)
