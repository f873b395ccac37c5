"""The constraint interface: what holds on every level of the stack.

A constraint gives, at a tick's configuration, a box and/or rows on the velocity dq (10, m/s and
rad/s)

    lb <= dq <= ub,        G dq <= h,

with a name for every box entry and every row, and says how it gives way where it cannot
hold (``softening``):

- ``NO_WORSE`` (bounds on where the robot may go: joint positions, speeds, wheel speeds,
  joint torque): dq = 0 must satisfy its box; a row already broken at the current q
  (h < 0) is softened to h = 0 ("no worse than now") and reported, and the stack solves
  a recovery level first that brings it back as fast as the other bounds allow.
- ``ADMIT_PREVIOUS`` (bounds on how fast the command may change: the acceleration torque,
  the wheels' acceleration): widened to admit the previous command as far as the
  ``NO_WORSE`` constraints allow it (the reachable previous command), so that slowing
  down is always possible and the QP stays feasible.

To add one: subclass :class:`Constraint`, implement ``names`` and ``compute``, and
register it (:func:`wmm_qp.control.register_constraint`, or the
``wmm_qp.constraints`` entry-point group). ``compute`` writes into the ``out`` it is given
(the assembler's slices of the stack's stacked bounds, kept for the controller's life:
a tick builds no per-constraint array) or, without one, into new arrays
(:meth:`Constraint.output`); one that returns new arrays all the same is copied into
``out``. A constraint whose rows vary from tick to tick (``varying_rows``: the clearance
pairs) is never given one.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from wmm_qp.control.stack.objective import NoOptions

if TYPE_CHECKING:
    from wmm_qp.control.configuration import Configuration
    from wmm_qp.control.stack.context import BuildContext

NO_WORSE = "no_worse"
ADMIT_PREVIOUS = "admit_previous"
SOFTENINGS = (NO_WORSE, ADMIT_PREVIOUS)


@dataclass
class Inequalities:
    """One constraint's bounds at a tick: a box (lb, ub: 10 entries, +-inf where free)
    and rows (G: k x 10, h: k), each optional; ``row_names``: this tick's names of the
    rows, for a constraint whose rows vary from tick to tick (else ``names().rows``)."""

    lb: np.ndarray | None = None
    ub: np.ndarray | None = None
    G: np.ndarray | None = None
    h: np.ndarray | None = None
    row_names: tuple[str, ...] | None = None


@dataclass(frozen=True)
class Names:
    """The names of a constraint's box entries (one per dq entry, for its box) and rows."""

    box: tuple[str, ...] = ()
    rows: tuple[str, ...] = ()


class Constraint(abc.ABC):
    """A box and/or rows on dq, with their names and their softening.

    Args:
        nq: the length of dq (for :meth:`output`'s arrays; 0 for a ``varying_rows`` one).
    """

    Options: ClassVar[type] = NoOptions
    softening: ClassVar[str] = NO_WORSE
    #: whether ``compute`` reads ``configuration.tau_s_rate_nm_s``
    needs_load_rate: bool = False
    #: an ``ADMIT_PREVIOUS`` box of what the actuators can do in a tick (the joints'
    #: acceleration): the reachable previous command stays inside it and the ``NO_WORSE``
    #: bounds are widened to admit it instead
    actuator_limit: ClassVar[bool] = False
    #: whether the number of rows changes from tick to tick (their names are then
    #: ``Inequalities.row_names``); otherwise the shape is the one ``names()`` gives: a
    #: box where it names the box entries, one row per row name
    varying_rows: ClassVar[bool] = False

    def __init__(self, nq: int = 0) -> None:
        self.name = type(self).__name__
        self.nq = int(nq)

    @abc.abstractmethod
    def names(self) -> Names:
        """Names of the box entries ('<joint>_position', ...) and of the rows."""

    @abc.abstractmethod
    def compute(
        self, configuration: Configuration, dt: float, out: Inequalities | None = None
    ) -> Inequalities:
        """This tick's box and rows (dt: the control period, s), before softening, written
        into ``out`` where given (entries of its G that are zero at every tick may be left
        alone: G starts at zero), else into :meth:`output`'s new arrays."""

    def output(self, out: Inequalities | None) -> Inequalities:
        """``out``, or new arrays of the shape :meth:`names` gives."""
        if out is not None:
            return out
        names, out = self.names(), Inequalities()
        if names.box:
            out.lb, out.ub = np.empty(self.nq), np.empty(self.nq)
        if names.rows:
            out.G, out.h = np.zeros((len(names.rows), self.nq)), np.empty(len(names.rows))
        return out

    @classmethod
    def from_params(cls, ctx: BuildContext, **params) -> Constraint:
        """The constraint a task file describes: ``cls(robot, Options(**params))``, or
        ``cls(robot)`` for a type without options."""
        if cls.Options is NoOptions:
            return cls(ctx.robot)
        return cls(ctx.robot, cls.Options(**params))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"
