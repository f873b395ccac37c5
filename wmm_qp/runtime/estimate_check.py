"""The loop's check of every force estimate before the robot follows it.

A torque-sensor bias below the reading guard's plausibility bound (1.25 tau_lim) passes
into the observer as if it were a force at the handle: 30 Nm on joint 2 reads as 91 N
and the robot drives itself. Three tests, every tick:

- ``RESIDUAL``: consistency. The observer's seven disturbance torques over-determine a
  force at the handle (three unknowns): the residual r = tau_d - J_m^T f_e of the fit is
  what no handle force explains: a sensor fault, or a contact elsewhere on the arm
  (a push on the forearm), where the joints can see it. max_j |r_j| / tau_lim_j >
  ``residual_max`` for ``RESIDUAL_PERSIST_S`` (a fault stays; the observer's transient
  after a one-tick spike does not, and that spike is harmless: the admittance's inertia).
- ``MAGNITUDE``: ||f_e|| > ``force_max_n`` (a cane's user leans and leads with tens of
  newtons, and a user who falls onto it while walking with up to about 140 N: the
  fall-risk family's heaviest stumble; at 80 N the check held the robot in 15 of 100 of
  those runs while its user walked on, and it caught no more faults of the safety
  family; a bias that looks exactly like a handle force shows as a large one, and a
  sudden one trips ``ONSET`` first).
- ``ONSET``: the change d = f_e(t) - f_e(t - 0.1 s) over 0.1 s: a downward load that
  grows (f_z < 0, d_z < 0) or is released (d_z > 0, down to no load) faster than
  ``onset_down_rate_max_n_s`` (1000 N/s), or the rest of d faster than
  ``onset_rate_max_n_s`` (500 N/s). A sensor step reaches the estimate at the observer's
  20 1/s (30 Nm on joint 2: 707 N/s, mostly along x); a user who falls onto the cane
  loads it downward: 75 N in 0.13 s read 512 N/s and held the robot in 5 of 500
  fall-risk runs while the whole change counted against 500 N/s; a user who lets go of a
  50 N lean at once unloads it as fast (510-528 N/s held 3 of 500 runs).

A trip (any of them) makes the loop hold the robot (braking command, the reference
frozen) until every test has passed and the estimate has stayed within the deadband for
``check_release_s``: a fault that stays keeps the robot held, a user who lets go gets it
back. What a bias that passes all three can still do is bounded by the admittance's top
speed (``[admittance] max_speed_m_s``).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from wmm_qp.compiled import V, kernel
from wmm_qp.estimation.config import ObserverConfig

RESIDUAL, MAGNITUDE, ONSET = 1, 2, 4
AXES = "xyz"
RATE_WINDOW_S = 0.1  # the onset rate's difference span (s): 10 ticks of noise averaging
RESIDUAL_PERSIST_S = 0.1  # the residual must stay above its bound this long (s)


class EstimateCheck:
    """``check(t_s, f_world_n, residual)`` -> the tripped bits of this tick; ``held``
    says whether the robot must hold this tick."""

    def __init__(self, cfg: ObserverConfig, dt_s: float) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be positive, got {dt_s!r}")
        self.residual_max = float(cfg.residual_max)
        self._residual_since_s: float | None = None
        self.force_max2 = float(cfg.force_max_n) ** 2
        self.rate_max_n_s = float(cfg.onset_rate_max_n_s)
        self.down_rate_max_n_s = float(cfg.onset_down_rate_max_n_s)
        self.down_rate_n_s = 0.0
        self.release_s = float(cfg.check_release_s)
        self.deadband_n = float(cfg.deadband_n)
        self._past: deque[tuple[float, np.ndarray]] = deque()
        self.held = False
        self.rate_n_s = 0.0
        self.trips = 0  # times it went from following to held
        self._quiet_since_s: float | None = None

    def check(self, t_s: float, f_world_n: np.ndarray, residual: float) -> int:
        """The bits this estimate trips (0: none), and ``held`` updated."""
        past = self._past
        past.append((t_s, f_world_n))
        while len(past) > 1 and t_s - past[1][0] >= RATE_WINDOW_S - 1e-9:
            past.popleft()
        t0, f0 = past[0]
        d2, f2, down = _onset_parts(f_world_n, f0)
        span = t_s - t0
        if span >= RATE_WINDOW_S - 1e-9:
            self.rate_n_s, self.down_rate_n_s = math.sqrt(d2) / span, down / span
        else:
            self.rate_n_s = self.down_rate_n_s = 0.0
        bits = 0
        if residual <= self.residual_max:
            self._residual_since_s = None
        else:  # NaN counts as above
            if self._residual_since_s is None:
                self._residual_since_s = t_s
            if t_s - self._residual_since_s >= RESIDUAL_PERSIST_S - 1e-9:
                bits |= RESIDUAL
        if not f2 <= self.force_max2:
            bits |= MAGNITUDE
        if self.rate_n_s > self.rate_max_n_s or self.down_rate_n_s > self.down_rate_max_n_s:
            bits |= ONSET
        if bits:
            if not self.held:
                self.trips += 1
            self.held = True
            self._quiet_since_s = None
        elif self.held:
            if np.abs(f_world_n).max() >= self.deadband_n:
                self._quiet_since_s = None
            elif self._quiet_since_s is None:
                self._quiet_since_s = t_s
            if self._quiet_since_s is not None and t_s - self._quiet_since_s >= self.release_s:
                self.held = False
                self._quiet_since_s = None
        return bits

    def trip_figures(self, bits: int, f_world_n: np.ndarray, residual_ratio: np.ndarray) -> list:
        """What tripped, one entry per test of ``bits``: the test, the joint (residual,
        1-based) or the world axis (magnitude, onset) where it is largest, its figure and
        the limit it passed (``residual_ratio``: |r_j| / tau_lim_j per joint)."""
        out = []
        if bits & RESIDUAL:
            j = int(np.nanargmax(residual_ratio)) if np.isfinite(residual_ratio).any() else 0
            value = float(residual_ratio[j])
            out.append(_figure("residual", "joint", j + 1, value, self.residual_max, "tau_lim"))
        if bits & MAGNITUDE:
            axis = AXES[int(np.argmax(np.abs(f_world_n)))]
            value, limit = float(np.linalg.norm(f_world_n)), math.sqrt(self.force_max2)
            out.append(_figure("magnitude", "axis", axis, value, limit, "N"))
        if bits & ONSET:
            if self.down_rate_n_s > self.down_rate_max_n_s:
                out.append(_figure("onset", "axis", "z (vertical load)", self.down_rate_n_s,
                                   self.down_rate_max_n_s, "N/s"))  # fmt: skip
            if self.rate_n_s > self.rate_max_n_s:
                axis = AXES[int(np.argmax(np.abs(f_world_n - self._past[0][1])))]
                out.append(_figure("onset", "axis", axis, self.rate_n_s, self.rate_max_n_s,
                                   "N/s"))  # fmt: skip
        return out


def _figure(test: str, where: str, at, value: float, limit: float, unit: str) -> dict:
    return {"test": test, where: at, "value": value, "limit": float(limit), "unit": unit}


_WHAT = {
    "residual": "the torque no handle force explains",
    "magnitude": "the estimated force",
    "onset": "the estimate's rate of change",
}


def describe_trip(event: dict) -> str:
    """One line for a person: when the robot was stopped, by what, on which joint or axis,
    with the figure and its limit."""
    parts = []
    for f in event.get("figures", ()):
        where = f"joint {f['joint']}" if "joint" in f else f"axis {f.get('axis', '?')}"
        parts.append(
            f"{_WHAT.get(f['test'], f['test'])} on {where}: {f['value']:.3g} {f['unit']}"
            f" (limit {f['limit']:.3g})"
        )
    tau_d = event.get("tau_d_nm")
    if tau_d:  # where the estimate came from: a sensor fault shows on its joint
        j = int(np.argmax(np.abs(tau_d)))
        parts.append(f"largest disturbance torque on joint {j + 1}: {tau_d[j]:.3g} Nm")
    return (
        f"safety stop at t = {event['t_s']:.3f} s: the estimate check tripped, "
        + "; ".join(parts or ["no figure"])
        + ". The robot is held (braking)."
    )


@kernel((V, V))
def _onset_parts(f, f0):  # pragma: no cover - compiled
    """(||d'||^2, ||f||^2, g) of the change d = f - f0: g = |d_z| of a downward load (the
    force on the robot, f_z < 0) that grows (d_z < 0) or is released (f0_z < 0, d_z > 0, up
    to -f0_z: beyond it the load is an upward pull), else 0, and d' = d without that part;
    the dot products BLAS's (np.dot), as numpy's ``@`` gives."""
    d = f - f0
    g = 0.0
    if f[2] < 0.0 and d[2] < 0.0:
        g = -d[2]
        d[2] = 0.0
    elif f0[2] < 0.0 and d[2] > 0.0:
        g = min(d[2], -f0[2])
        d[2] -= g
    return np.dot(d, d), np.dot(f, f), g
