"""The objective interface: what one level of the stack minimises.

An objective gives, at a tick's configuration, rows (A, b) of

    min ||A dq - b||^2        (A: k x 10, b: k; dq in m/s and rad/s, b in the rows' units)

and a weight that sets its share of the level it sits in: a level minimises
sum_i w_i ||A_i dq - b_i||^2. The number of rows may change from tick to tick (zero: the
objective asks nothing now). An objective owns its targets and gains: what the tick
brings besides the configuration (the admittance's reference twist) it is given by the
controller before the solve (``set_twist``, for an objective that ``follows_reference``).
An objective with memory between ticks (FEAE's schedule) is shown the command sent after
each solve (``observe``) and told when a run starts again (``reset``).

To add one: subclass :class:`Objective`, implement ``rows``, and register it by name
(:func:`wmm_qp.control.register_objective`, or the ``wmm_qp.objectives``
entry-point group) so a task file can name it. Its ``Options`` dataclass (fields made
with :func:`wmm_qp.options.option`, checked by :class:`wmm_qp.options.CheckedOptions`)
is the one definition of its parameters: a task file's ``[stack.<name>]`` block sets
them by the same names, and ``from_params`` makes the element with them.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from typing import TYPE_CHECKING, ClassVar

import numpy as np

if TYPE_CHECKING:
    from wmm_qp.control.configuration import Configuration
    from wmm_qp.control.stack.context import BuildContext


@dataclasses.dataclass(frozen=True)
class NoOptions:
    """An element without parameters (besides an objective's weight)."""


class Objective(abc.ABC):
    """Rows (A, b) of ||A dq - b||^2 and a weight ``weight`` > 0 (None: the type's
    ``default_weight``)."""

    Options: ClassVar[type] = NoOptions
    #: the weight where a stack gives it none (a task file's block without ``weight``)
    default_weight: ClassVar[float] = 1.0
    #: whether ``rows`` reads ``state.tau_s_rate_nm_s`` (the controller then estimates
    #: the load's rate)
    needs_load_rate: ClassVar[bool] = False
    #: whether the controller gives it the admittance's reference twist each tick
    #: (``set_twist(dx_r_world)``, 6: m/s and rad/s, world, at the end effector)
    follows_reference: bool = False

    def __init__(self, weight: float | None = None) -> None:
        if weight is None:
            weight = self.default_weight
        if not (isinstance(weight, (int, float)) and math.isfinite(weight) and weight > 0):
            raise ValueError(f"weight must be a positive number, got {weight!r}")
        self.weight = float(weight)
        self.name = type(self).__name__

    @abc.abstractmethod
    def rows(self, configuration: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """(A (k x 10), b (k)) at this tick's configuration; k may be 0."""

    def error(self, configuration: Configuration, dq: np.ndarray) -> np.ndarray:
        """The objective's error at dq in its target's units (A dq - b by default)."""
        A, b = self.rows(configuration)
        return A @ dq - b

    @classmethod
    def from_params(cls, ctx: BuildContext, weight: float | None = None, **params) -> Objective:
        """The objective a task file describes: ``cls(robot, Options(**params),
        weight=weight)``, or ``cls(robot, weight=weight)`` for a type without options."""
        if cls.Options is NoOptions:
            return cls(ctx.robot, weight=weight)
        return cls(ctx.robot, cls.Options(**params), weight=weight)

    def observe(self, configuration: Configuration, dq: np.ndarray, dt: float) -> None:  # noqa: B027
        """After the solve: the command sent at ``configuration`` (dq, 10) over the control
        period ``dt`` (s). For an objective that keeps memory between ticks (FEAE's
        schedule); nothing by default."""

    def reset(self) -> None:  # noqa: B027 - an optional hook
        """Forget what was kept between ticks (a new run); nothing by default."""

    def set_twist(self, twist_world: np.ndarray) -> None:
        """The admittance's reference twist (6, world, m/s and rad/s) this tick; an
        objective that ``follows_reference`` defines it."""
        raise NotImplementedError(
            f"{self.name} follows the reference: it must define set_twist(twist_world)"
        )

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, weight={self.weight:g})"
