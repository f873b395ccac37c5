"""The constraint interface: what holds on every level of the stack.

A constraint gives, at a tick's state, a box and/or rows on the velocity dq (10, m/s and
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

To add one: subclass :class:`Constraint`, implement ``compute`` and ``names``, and
register it (:func:`wmm_qp.control.register_constraint`, or the
``wmm_qp.constraints`` entry-point group). A constraint of the same shape every tick
may subclass :class:`~wmm_qp.control.stack.fixed_shape.FixedShapeConstraint` instead
and implement ``write``: it then writes in place into the stack's stacked bounds.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from wmm_qp.control.stack.objective import NoOptions

if TYPE_CHECKING:
    from wmm_qp.control.stack.context import BuildContext
    from wmm_qp.control.state import TickState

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
    """A box and/or rows on dq, with their names and their softening."""

    Options: ClassVar[type] = NoOptions
    softening: ClassVar[str] = NO_WORSE
    #: whether ``compute`` reads ``state.tau_s_rate_nm_s``
    needs_load_rate: ClassVar[bool] = False
    #: an ``ADMIT_PREVIOUS`` box of what the actuators can do in a tick (the joints'
    #: acceleration): the reachable previous command stays inside it and the ``NO_WORSE``
    #: bounds are widened to admit it instead (fixed-shape constraints only)
    actuator_limit: ClassVar[bool] = False

    def __init__(self) -> None:
        self.name = type(self).__name__

    @abc.abstractmethod
    def compute(self, state: TickState) -> Inequalities:
        """This tick's box and rows, before softening."""

    @abc.abstractmethod
    def names(self) -> Names:
        """Names of the box entries ('<joint>_position', ...) and of the rows."""

    @classmethod
    def from_params(cls, ctx: BuildContext, **params) -> Constraint:
        """The constraint a task file describes (params checked against ``Options``)."""
        return cls(ctx.robot, **params)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"
