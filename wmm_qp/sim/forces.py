"""External forces on the robot: the user's hand and payloads, as scheduled segments.

Every segment acts from ``start_s`` to ``end_s`` (zero outside), in the world frame (N),
at the origin of a body: the handle unless ``body`` names another (a push on the forearm).
Shapes, with tau = t - start_s, T = end_s - start_s and F = ``force_world_n``:

- ``trapezoid`` (the default): e(t) F, the envelope e ramping linearly from 0 to 1 over
  ``ramp_s``, holding, and ramping back to 0 over the last ``ramp_s``;
- ``bump``: sin^2(pi tau / T) F, a smooth push that peaks halfway (``ramp_s`` ignored);
- ``sine``: e(t) (F_0 + F sin(2 pi f tau + phi)), f = ``frequency_hz``, phi =
  ``phase_deg``, F_0 = ``offset_world_n``;
- ``chirp``: e(t) (F_0 + F sin(theta(tau))), the frequency sweeping from f_0 =
  ``frequency_hz`` to f_1 = ``frequency_end_hz``: ``linear``, theta = 2 pi (f_0 tau +
  (f_1 - f_0) tau^2 / (2 T)) + phi, or ``log``, theta = 2 pi f_0 T (k^(tau/T) - 1) / ln k
  + phi with k = f_1 / f_0;
- ``csv``: a recorded force (:class:`RecordedForce`), its times from ``start_s``.

The handle forces' sum is the ground truth an F/T sensor at the handle would measure; a
force on another body is not part of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wmm_qp.sim.recorded_force import RecordedForce

FORCE_KINDS = ("user", "payload")
FORCE_SHAPES = ("trapezoid", "bump", "sine", "chirp", "csv")
SWEEPS = ("linear", "log")
HANDLE = ""  # the ``body`` of a segment on the handle
# s: slack on comparisons of times (2.1 + 0.1 and 2.3 - 0.1 are 2e-16 apart from their
# real values; a control tick is at least 1e-5 s, so 1e-9 s changes no tick)
TIME_TOL_S = 1e-9
_OSCILLATING = ("sine", "chirp")
_ENVELOPED = ("trapezoid", "sine", "chirp")


@dataclass(frozen=True)
class ForceSegment:
    """One force acting from ``start_s`` to ``end_s`` (s); see the module for shapes."""

    start_s: float
    end_s: float
    force_world_n: tuple[float, float, float]
    ramp_s: float = 0.5
    kind: str = "user"
    shape: str = "trapezoid"
    frequency_hz: float = 0.0
    frequency_end_hz: float = 0.0
    phase_deg: float = 0.0
    offset_world_n: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sweep: str = "linear"
    body: str = HANDLE
    recording: RecordedForce | None = None

    def validate(self) -> None:
        if self.kind not in FORCE_KINDS:
            raise ValueError(f"kind: must be one of {', '.join(FORCE_KINDS)}, got {self.kind!r}")
        if self.shape not in FORCE_SHAPES:
            raise ValueError(f"shape: must be one of {', '.join(FORCE_SHAPES)}, got {self.shape!r}")
        if self.end_s <= self.start_s:
            raise ValueError(f"end_s: must be after start_s ({self.start_s}), got {self.end_s}")
        if self.shape in _ENVELOPED and 2.0 * self.ramp_s > self.end_s - self.start_s + TIME_TOL_S:
            raise ValueError(
                f"ramp_s: two ramps must fit between start_s and end_s (2 x {self.ramp_s:g} s"
                f" > {self.end_s - self.start_s:g} s)"
            )
        oscillating = self.shape in _OSCILLATING
        for key, used in (
            ("frequency_hz", oscillating),
            ("phase_deg", oscillating),
            ("offset_world_n", oscillating),
            ("frequency_end_hz", self.shape == "chirp"),
            ("sweep", self.shape == "chirp"),
            ("recording", self.shape == "csv"),
        ):
            if not used and getattr(self, key) != ForceSegment.__dataclass_fields__[key].default:
                raise ValueError(f"{key}: not used by shape {self.shape!r}")
        if oscillating and not (math.isfinite(self.frequency_hz) and self.frequency_hz > 0):
            raise ValueError(f"frequency_hz: must be positive, got {self.frequency_hz!r}")
        if self.shape == "chirp":
            if not (math.isfinite(self.frequency_end_hz) and self.frequency_end_hz > 0):
                raise ValueError(
                    f"frequency_end_hz: must be positive, got {self.frequency_end_hz!r}"
                )
            if self.sweep not in SWEEPS:
                raise ValueError(f"sweep: must be one of {', '.join(SWEEPS)}, got {self.sweep!r}")
        if self.shape == "csv" and self.recording is None:
            raise ValueError("file: a csv segment needs its recorded force")

    @property
    def holds(self) -> tuple[float, float] | None:
        """The interval (s) over which the force is constant, or None (a varying shape)."""
        if self.shape != "trapezoid":
            return None
        return self.start_s + self.ramp_s, self.end_s - self.ramp_s

    def _envelope(self, t_s: float) -> float:
        if self.ramp_s <= 0.0:
            return 1.0
        return float(min(1.0, (t_s - self.start_s) / self.ramp_s, (self.end_s - t_s) / self.ramp_s))

    def _theta(self, tau_s: float) -> float:
        """The oscillation's phase (rad) tau_s after the start."""
        f0, phi = self.frequency_hz, math.radians(self.phase_deg)
        if self.shape == "sine":
            return 2.0 * math.pi * f0 * tau_s + phi
        T, f1 = self.end_s - self.start_s, self.frequency_end_hz
        if self.sweep == "linear" or f1 == f0:
            return 2.0 * math.pi * (f0 * tau_s + (f1 - f0) * tau_s * tau_s / (2.0 * T)) + phi
        k = f1 / f0
        return 2.0 * math.pi * f0 * T * (k ** (tau_s / T) - 1.0) / math.log(k) + phi

    def frequency_at(self, t_s: float) -> float:
        """Instantaneous frequency (Hz) of a sine or chirp at t_s."""
        f0, f1 = self.frequency_hz, self.frequency_end_hz
        if self.shape == "sine":
            return f0
        u = (t_s - self.start_s) / (self.end_s - self.start_s)
        return f0 + (f1 - f0) * u if self.sweep == "linear" else f0 * (f1 / f0) ** u

    def profile(self, t_s: float) -> float:
        """Scale of ``force_world_n`` at time t_s: in [0, 1] (trapezoid, bump), in [-1, 1]
        (sine, chirp; their offset apart); 0 for a csv segment."""
        if t_s <= self.start_s or t_s >= self.end_s:
            return 0.0
        if self.shape == "bump":
            return float(np.sin(np.pi * (t_s - self.start_s) / (self.end_s - self.start_s)) ** 2)
        if self.shape == "trapezoid":
            return self._envelope(t_s)
        if self.shape in _OSCILLATING:
            return self._envelope(t_s) * math.sin(self._theta(t_s - self.start_s))
        return 0.0

    def force_at(self, t_s: float) -> np.ndarray:
        """The segment's force (N, world) at t_s."""
        if self.shape == "csv":
            if t_s <= self.start_s or t_s >= self.end_s:
                return np.zeros(3)
            return self.recording.at(t_s - self.start_s)
        f = self.profile(t_s) * np.asarray(self.force_world_n, dtype=float)
        if self.shape in _OSCILLATING and any(self.offset_world_n):
            if self.start_s < t_s < self.end_s:
                f = f + self._envelope(t_s) * np.asarray(self.offset_world_n, dtype=float)
        return f

    def as_table(self) -> dict[str, Any]:
        """The segment as a run's meta records it (JSON): the shape's own keys only."""
        out: dict[str, Any] = {
            "start_s": self.start_s,
            "end_s": self.end_s,
            "ramp_s": self.ramp_s,
            "kind": self.kind,
            "shape": self.shape,
            "force_world_n": list(self.force_world_n),
        }
        if self.shape in _OSCILLATING:
            out.update(frequency_hz=self.frequency_hz, phase_deg=self.phase_deg,
                       offset_world_n=list(self.offset_world_n))  # fmt: skip
        if self.shape == "chirp":
            out.update(frequency_end_hz=self.frequency_end_hz, sweep=self.sweep)
        if self.shape == "csv":
            out["file"] = self.recording.source
        if self.body != HANDLE:
            out["body"] = self.body
        return out


class ForceSchedule:
    """The sum of segments: ``force_at(t)`` is the true external force at the handle (N);
    ``force_on(t, body)`` the force on another body."""

    def __init__(self, segments: list[ForceSegment] | tuple[ForceSegment, ...] = ()) -> None:
        for seg in segments:
            seg.validate()
        self.segments = tuple(segments)
        self.bodies = tuple(sorted({s.body for s in self.segments} - {HANDLE}))
        # per handle segment: kind, its force as an array, whether a zero profile may be
        # skipped (0 x a finite force adds +-0 to a sum that starts at +0: no change), and
        # whether its force is profile x force (else force_at gives it)
        self._parts = tuple(
            (seg, seg.kind, f, math.isfinite(sum(f)), seg.shape in ("trapezoid", "bump"))
            for seg in self.segments
            if seg.body == HANDLE
            for f in (tuple(float(x) for x in seg.force_world_n),)
        )

    def force_at(self, t_s: float, kind: str | None = None) -> np.ndarray:
        """The sum of the handle segments' forces (of one kind, if given) at t_s (N,
        world); the same numbers as adding every ``seg.force_at(t_s)`` to zeros."""
        f0 = f1 = f2 = 0.0  # floats: numpy's float64 sums, without its per-call cost
        for seg, seg_kind, force, finite, scaled in self._parts:
            if kind is None or seg_kind == kind:
                if scaled:
                    p = seg.profile(t_s)
                    if p == 0.0 and finite:
                        continue
                    g0, g1, g2 = p * force[0], p * force[1], p * force[2]
                else:
                    g0, g1, g2 = seg.force_at(t_s).tolist()
                f0, f1, f2 = f0 + g0, f1 + g1, f2 + g2
        return np.array((f0, f1, f2))

    def force_on(self, t_s: float, body: str) -> np.ndarray:
        """The sum of the forces on a named body at t_s (N, world)."""
        f = np.zeros(3)
        for seg in self.segments:
            if seg.body == body:
                f += seg.force_at(t_s)
        return f

    def __len__(self) -> int:
        return len(self.segments)
