"""Constraints of a fixed shape, written in place into the stack's stacked bounds.

Most constraints give the same shape every tick: a box on dq or not, and the same number
of rows. Such a constraint writes its bounds into slices of the assembler's buffers
(:meth:`FixedShapeConstraint.write`), kept for the controller's life, so that a tick
builds no list and no per-constraint array; :meth:`~FixedShapeConstraint.compute` (the
:class:`~wmm_qp.control.stack.constraint.Constraint` protocol) is the same
:meth:`~FixedShapeConstraint.write` into new arrays. A constraint whose rows vary from
tick to tick (the clearance pairs) implements ``compute`` alone.
"""

from __future__ import annotations

import abc
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from wmm_qp.control.stack.constraint import Constraint, Inequalities

if TYPE_CHECKING:
    from wmm_qp.control.state import TickState


class FixedShapeConstraint(Constraint):
    """A constraint with a box (``has_box``) and/or ``n_rows`` rows on dq (``nq``
    entries) every tick, written in place.

    Args:
        nq: the length of dq.
        n_rows: the number of rows (0: a box only).
    """

    #: whether the constraint gives a box (lb and ub, +-inf where free)
    has_box: ClassVar[bool] = False

    def __init__(self, nq: int, n_rows: int = 0) -> None:
        super().__init__()
        self.nq, self.n_rows = int(nq), int(n_rows)

    @abc.abstractmethod
    def write(
        self,
        state: TickState,
        lb: np.ndarray | None,
        ub: np.ndarray | None,
        G: np.ndarray | None,
        h: np.ndarray | None,
    ) -> None:
        """This tick's box into lb, ub (nq each; None without a box) and rows into G
        (n_rows x nq), h (n_rows; None without rows), before softening. Entries of G
        that are zero at every tick may be left alone: G starts at zero."""

    def compute(self, state: TickState) -> Inequalities:
        lb = ub = G = h = None
        if self.has_box:
            lb, ub = np.empty(self.nq), np.empty(self.nq)
        if self.n_rows:
            G, h = np.zeros((self.n_rows, self.nq)), np.empty(self.n_rows)
        self.write(state, lb, ub, G, h)
        return Inequalities(lb=lb, ub=ub, G=G, h=h)
