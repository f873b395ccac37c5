"""An external force on the handle from outside the task file (a person dragging it in the
viewer), added to the task's force schedule where the simulated robot reads it.

``with_external_force(plant, source)`` makes the MuJoCo plant apply, at every physics step,
the task's scheduled force plus ``source.force_world_n(t_s)`` (N, world frame, at the
handle): it is logged as part of the true force (``f_true_world_n``) like any scheduled
push, so the observer, the admittance and the metrics treat it the same way.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from wmm_qp.errors import WmmError


class ForceSource(Protocol):
    def force_world_n(self, t_s: float) -> np.ndarray: ...


class ScheduleWithExternalForce:
    """A force schedule (``force_at(t, kind)``, ``len``) plus a live source: the sum for
    the total force, the schedule's alone for a kind (the source is a push, not a
    payload)."""

    def __init__(self, schedule, source: ForceSource) -> None:
        if not callable(getattr(source, "force_world_n", None)):
            raise WmmError("an external force source needs force_world_n(t_s) -> 3 numbers (N)")
        self.schedule = schedule
        self.source = source

    def force_at(self, t_s: float, kind: str | None = None) -> np.ndarray:
        f = self.schedule.force_at(t_s, kind) if len(self.schedule) else np.zeros(3)
        if kind is not None and kind != "user":
            return f
        return f + np.asarray(self.source.force_world_n(t_s), dtype=float).reshape(3)

    def __len__(self) -> int:
        return len(self.schedule) + 1


def with_external_force(plant, source: ForceSource):
    """Give ``plant`` (the MuJoCo plant, maybe inside a fault wrapper) the source."""
    inner = plant
    while not hasattr(inner, "forces") and hasattr(inner, "inner"):
        inner = inner.inner
    if not hasattr(inner, "forces"):
        raise WmmError("an external force needs the MuJoCo plant (mode closed_loop or hold)")
    inner.forces = ScheduleWithExternalForce(inner.forces, source)
    return inner
