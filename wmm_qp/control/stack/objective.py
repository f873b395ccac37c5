"""The objective interface: what one level of the stack minimises.

An objective gives, at a tick's state, rows (A, b) of

    min ||A dq - b||^2        (A: k x 10, b: k; dq in m/s and rad/s, b in the rows' units)

and a weight that sets its share of the level it sits in: a level minimises
sum_i w_i ||A_i dq - b_i||^2. The number of rows may change from tick to tick (zero: the
objective asks nothing now).

To add one: subclass :class:`Objective`, implement ``rows``, and register it by name
(:func:`wmm_qp.control.register_objective`, or the ``wmm_qp.objectives``
entry-point group) so a task file can name it. Its ``Options`` dataclass (fields made
with :func:`wmm_qp.options.option`) lists the parameters a task file may set; the
registry validates them and calls ``from_params``.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np

if TYPE_CHECKING:
    from wmm_qp.control.stack.context import BuildContext
    from wmm_qp.control.state import TickState


@dataclasses.dataclass(frozen=True)
class NoOptions:
    """An element without parameters (besides an objective's weight)."""


class Objective(abc.ABC):
    """Rows (A, b) of ||A dq - b||^2 and a weight ``weight`` > 0."""

    Options: ClassVar[type] = NoOptions
    #: the weight where a stack gives it none (a task file's block without ``weight``)
    default_weight: ClassVar[float] = 1.0
    #: whether ``rows`` reads ``state.tau_s_rate_nm_s`` (the controller then estimates
    #: the load's rate)
    needs_load_rate: ClassVar[bool] = False

    def __init__(self, weight: float = 1.0) -> None:
        if not (isinstance(weight, (int, float)) and math.isfinite(weight) and weight > 0):
            raise ValueError(f"weight must be a positive number, got {weight!r}")
        self.weight = float(weight)
        self.name = type(self).__name__

    @abc.abstractmethod
    def rows(self, state: TickState) -> tuple[np.ndarray, np.ndarray]:
        """(A (k x 10), b (k)) at this tick's state; k may be 0."""

    @classmethod
    def from_params(cls, ctx: BuildContext, weight: float = 1.0, **params) -> Objective:
        """The objective a task file describes (params checked against ``Options``)."""
        return cls(ctx.robot, weight=weight, **params)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, weight={self.weight:g})"
