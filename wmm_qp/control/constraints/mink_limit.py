"""Any mink limit as a constraint of the stack."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from wmm_qp.control.mink_configuration import MinkConfiguration
from wmm_qp.control.stack.constraint import Constraint, Inequalities, Names


class MinkLimit(Constraint):
    """A mink limit's rows on our velocity dq.

    mink's limit bounds a step dq_step = v dt (v = dq, :mod:`wmm_qp.control.mink_configuration`)
    by G dq_step <= h (``compute_qp_inequalities(configuration, dt)``); on the velocity
    that is

        G dq <= h / dt,

    one row each, named ``<name>[i]`` (i: the row's place in mink's, whose rows of h = inf,
    e.g. a collision pair out of range, are left out), with the stack's ``NO_WORSE``
    softening (a row already broken, h < 0, holds at h = 0 and the recovery level brings
    it back).

    ``limit``: the mink limit object; ``model``: the MuJoCo model its configuration is of
    (default: the limit's own ``model``, else
    :func:`~wmm_qp.control.mink_configuration.mink_model`; a collision limit's geom
    pairs need one whose geoms may collide, as that one's do); ``name``: its name in the
    stack (default: the mink class's, e.g. ``CollisionAvoidanceLimit``).
    """

    #: the mink class of a task-file element type (``type = "mink.ConfigurationLimit"``)
    mink_class: ClassVar[type | None] = None
    varying_rows: ClassVar[bool] = True  # a collision pair's row only while in range

    def __init__(self, robot, limit: Any, model=None, name: str | None = None) -> None:
        super().__init__()
        from mink import Limit

        if not isinstance(limit, Limit):
            raise TypeError(f"{limit!r} is not a mink limit (mink.Limit)")
        self.configuration = MinkConfiguration.of(limit, robot, model)
        self.limit = limit
        self.name = name or type(limit).__name__
        self._row_names: tuple[str, ...] = ()

    def names(self) -> Names:
        return Names()  # the rows are the tick's (Inequalities.row_names)

    def compute(self, configuration, dt: float, out: Inequalities | None = None) -> Inequalities:
        G, h = self.limit.compute_qp_inequalities(self.configuration.at(configuration.q), dt)
        finite = np.isfinite(h) if G is not None else None  # out-of-range pairs: h = inf
        if finite is None or not finite.any():
            return Inequalities()
        if len(self._row_names) != len(h) or self._row_names[:1] != (f"{self.name}[0]",):
            self._row_names = tuple(f"{self.name}[{i}]" for i in range(len(h)))
        if finite.all():
            return Inequalities(G=G, h=h / dt, row_names=self._row_names)
        names = tuple(self._row_names[i] for i in np.flatnonzero(finite))
        return Inequalities(G=G[finite], h=h[finite] / dt, row_names=names)

    def __repr__(self) -> str:
        return f"MinkLimit(name={self.name!r}, limit={type(self.limit).__name__})"
