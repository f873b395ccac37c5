"""External forces at the handle: the user's hand and payloads, as scheduled segments.

A ``trapezoid`` segment (the default) ramps linearly from zero to its force over
``ramp_s``, holds, and ramps back to zero over the last ``ramp_s`` before ``end_s``. A
``bump`` segment is a raised cosine, sin^2(pi (t - start_s) / (end_s - start_s)): a smooth
push that peaks at its force halfway (``ramp_s`` is ignored). Forces are in the world frame (N),
applied at the handle; their sum is the ground truth an F/T sensor would measure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FORCE_KINDS = ("user", "payload")
FORCE_SHAPES = ("trapezoid", "bump")


@dataclass(frozen=True)
class ForceSegment:
    """One force acting on the handle from ``start_s`` to ``end_s`` (s)."""

    start_s: float
    end_s: float
    force_world_n: tuple[float, float, float]
    ramp_s: float = 0.5
    kind: str = "user"
    shape: str = "trapezoid"

    def validate(self) -> None:
        if self.kind not in FORCE_KINDS:
            raise ValueError(f"kind: must be one of {', '.join(FORCE_KINDS)}, got {self.kind!r}")
        if self.shape not in FORCE_SHAPES:
            raise ValueError(f"shape: must be one of {', '.join(FORCE_SHAPES)}, got {self.shape!r}")
        if self.end_s <= self.start_s:
            raise ValueError(f"end_s: must be after start_s ({self.start_s}), got {self.end_s}")
        if self.shape == "trapezoid" and 2.0 * self.ramp_s > self.end_s - self.start_s:
            raise ValueError("ramp_s: two ramps must fit between start_s and end_s")

    def profile(self, t_s: float) -> float:
        """Scale in [0, 1] of the segment's force at time t_s."""
        if t_s <= self.start_s or t_s >= self.end_s:
            return 0.0
        if self.shape == "bump":
            return float(np.sin(np.pi * (t_s - self.start_s) / (self.end_s - self.start_s)) ** 2)
        if self.ramp_s <= 0.0:
            return 1.0
        return float(min(1.0, (t_s - self.start_s) / self.ramp_s, (self.end_s - t_s) / self.ramp_s))

    def force_at(self, t_s: float) -> np.ndarray:
        return self.profile(t_s) * np.asarray(self.force_world_n, dtype=float)


class ForceSchedule:
    """The sum of segments: ``force_at(t)`` is the true external force at the handle (N)."""

    def __init__(self, segments: list[ForceSegment] | tuple[ForceSegment, ...] = ()) -> None:
        for seg in segments:
            seg.validate()
        self.segments = tuple(segments)
        # per segment: kind, its force as an array, and whether a zero profile may be
        # skipped (0 x a finite force adds +-0 to a sum that starts at +0: no change)
        self._parts = tuple(
            (seg, seg.kind, f, bool(np.isfinite(f).all()))
            for seg in self.segments
            for f in (np.asarray(seg.force_world_n, dtype=float),)
        )

    def force_at(self, t_s: float, kind: str | None = None) -> np.ndarray:
        """The sum of the segments' forces (of one kind, if given) at t_s (N, world);
        the same numbers as adding every ``seg.force_at(t_s)`` to zeros."""
        f = np.zeros(3)
        for seg, seg_kind, force, finite in self._parts:
            if kind is None or seg_kind == kind:
                p = seg.profile(t_s)
                if p != 0.0 or not finite:
                    f += p * force
        return f

    def __len__(self) -> int:
        return len(self.segments)
