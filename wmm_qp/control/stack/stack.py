"""A stack: ordered levels of weighted objectives, and the constraints that hold on all.

    level 1:  min  sum_i w_i ||A_i dq - b_i||^2           (objectives of level 1)
    level k:  the same over the dq that keep every level above at its optimum
    every level: lb <= dq <= ub, G dq <= h                 (the constraints)

solved strictly (lexicographically) by :class:`wmm_qp.control.hqp.StackController`; a
one-level stack is a weighted QP. Build one from Python::

    stack = Stack(
        levels=[[EndEffectorVelocity()], [FeaeVelocity(robot)], [JointCentring(robot)]],
        constraints=[JointPositionLimit(robot), JointSpeedLimit(robot)],
    )

or from a task file's ``[stack]`` table (:mod:`wmm_qp.control.stack.spec`).
"""

from __future__ import annotations

import math

import numpy as np

from wmm_qp.control.qp.problem import LeastSquaresLevel
from wmm_qp.control.stack.constraint import Constraint
from wmm_qp.control.stack.objective import Objective


class Stack:
    """``levels``: a list of levels, each a list of objectives (highest priority first);
    ``constraints``: the constraints every level keeps, assembled in this order."""

    def __init__(self, levels: list[list[Objective]], constraints: list[Constraint]) -> None:
        levels = [list(level) for level in levels]
        if not levels or any(not level for level in levels):
            raise ValueError("a stack needs at least one level, and every level an objective")
        for obj in (o for level in levels for o in level):
            if not isinstance(obj, Objective):
                raise TypeError(f"{obj!r} is not an Objective")
        for c in constraints:
            if not isinstance(c, Constraint):
                raise TypeError(f"{c!r} is not a Constraint")
        names = [o.name for level in levels for o in level] + [c.name for c in constraints]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"names must be unique in a stack: {', '.join(dup)}")
        self.levels = levels
        self.constraints = list(constraints)
        self.needs_load_rate = any(o.needs_load_rate for level in levels for o in level)

    @property
    def primary(self) -> Objective:
        """The stack's first objective (the end effector's twist in the default stack):
        the one a ``primary_stuck`` status is about."""
        return self.levels[0][0]

    def level_rows(self, state) -> tuple[list[LeastSquaresLevel], tuple[np.ndarray, np.ndarray]]:
        """Each level's rows at ``state``, levels with no rows this tick left out, and the
        primary objective's own rows (A, b).

        A level with several objectives that have rows stacks sqrt(w_i) A_i and
        sqrt(w_i) b_i; a level where only one has rows keeps that objective's rows as
        they are (in a strict level a lone objective's weight changes nothing)."""
        out = []
        primary = None
        for k, level in enumerate(self.levels):
            parts = []
            for obj in level:
                A, b = obj.rows(state)
                if primary is None:
                    primary = (A, b)
                if A.shape[0]:
                    parts.append((obj, A, b))
            if not parts:
                continue
            if len(parts) == 1:
                obj, A, b = parts[0]
                out.append(LeastSquaresLevel(A, b, obj.name, k))
                continue
            scale = [math.sqrt(obj.weight) for obj, _, _ in parts]
            A = np.vstack([s * A for s, (_, A, _) in zip(scale, parts, strict=True)])
            b = np.concatenate([s * b for s, (_, _, b) in zip(scale, parts, strict=True)])
            name = "+".join(obj.name for obj, _, _ in parts)
            out.append(LeastSquaresLevel(A, b, name, k))
        return out, primary

    def describe(self) -> dict:
        """The stack as data: level names and weights, constraint names."""
        return {
            "levels": [[{"name": o.name, "weight": o.weight} for o in lv] for lv in self.levels],
            "constraints": [c.name for c in self.constraints],
        }
