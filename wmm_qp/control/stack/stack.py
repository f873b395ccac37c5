"""A stack: ordered levels of weighted objectives, and the constraints that hold on all.

    level 1:  min  sum_i w_i ||A_i dq - b_i||^2           (objectives of level 1)
    level k:  the same over the dq that keep every level above at its optimum
    every level: lb <= dq <= ub, G dq <= h                 (the constraints)

solved strictly (lexicographically) by :func:`wmm_qp.control.solve.solve_stack`; a
one-level stack is a weighted QP. Build one from Python::

    stack = Stack(
        levels=[[EndEffectorVelocity(robot)], [FeaeVelocity(robot)], [JointCentring(robot)]],
        constraints=[JointPositionLimit(robot), JointSpeedLimit(robot)],
    )

or from a task file's ``[stack]`` table (:mod:`wmm_qp.control.stack_spec`).
"""

from __future__ import annotations

import math

import numpy as np

from wmm_qp.compiled import F8, M, V, kernel
from wmm_qp.control.qp.problem import LeastSquaresLevel
from wmm_qp.control.stack.bounds import BoundAssembler, BoundSet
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
        #: whether an objective, or a constraint, reads the load's rate
        self.objectives_need_load_rate = any(o.needs_load_rate for lv in levels for o in lv)
        self.constraints_need_load_rate = any(c.needs_load_rate for c in constraints)
        self.reference_followers = [o for lv in levels for o in lv if o.follows_reference]
        for o in self.reference_followers:
            if type(o).set_twist is Objective.set_twist:
                raise TypeError(f"{o.name} follows the reference: define set_twist(twist_world)")
        # the objectives that keep memory between ticks (observe, reset)
        self._stateful = [
            o for lv in levels for o in lv
            if type(o).observe is not Objective.observe or type(o).reset is not Objective.reset
        ]  # fmt: skip
        self._assembler: BoundAssembler | None = None

    def assembler(self, robot) -> BoundAssembler:
        """The stack's bound assembler for ``robot`` (made on first use, then kept: its
        buffers are the constraints' ``out``)."""
        if self._assembler is None:
            self._assembler = BoundAssembler(self.constraints, robot.nq, robot.n_base)
        return self._assembler

    def bounds(self, configuration, dt: float) -> BoundSet:
        """Every constraint's bounds at ``configuration`` over ``dt`` (s), assembled."""
        return self.assembler(configuration.robot).assemble(configuration, dt)

    def set_reference(self, dx_r_world: np.ndarray) -> None:
        """The admittance's reference twist (6, world, m/s and rad/s) as the target of
        every objective that follows it."""
        for objective in self.reference_followers:
            objective.set_twist(dx_r_world)

    def observe(self, configuration, dq: np.ndarray, dt: float) -> None:
        """The command sent at ``configuration`` (dq, 10) over ``dt`` (s), shown to every
        objective that keeps memory between ticks."""
        for objective in self._stateful:
            objective.observe(configuration, dq, dt)

    def reset(self) -> None:
        """Every objective forgets what it kept between ticks."""
        for objective in self._stateful:
            objective.reset()

    def find(self, kind: type) -> list:
        """The stack's objectives of type ``kind`` (subclasses too), in level order."""
        return [o for lv in self.levels for o in lv if isinstance(o, kind)]

    @property
    def primary(self) -> Objective:
        """The stack's first objective (the end effector's twist in the default stack):
        the one a ``primary_stuck`` status is about."""
        return self.levels[0][0]

    def level_rows(
        self, configuration
    ) -> tuple[list[LeastSquaresLevel], tuple[np.ndarray, np.ndarray]]:
        """Each level's rows at ``configuration``, levels with no rows this tick left out, and the
        primary objective's own rows (A, b).

        A level with several objectives that have rows stacks sqrt(w_i) A_i and
        sqrt(w_i) b_i; a level where only one has rows keeps that objective's rows as
        they are (in a strict level a lone objective's weight changes nothing)."""
        out = []
        primary = None
        for k, level in enumerate(self.levels):
            parts = []
            for obj in level:
                A, b = obj.rows(configuration)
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
            obj, A, b = parts[0]
            scale = math.sqrt(obj.weight)
            for obj, A_i, b_i in parts[1:]:
                A, b = _stack_scaled(A, b, scale, A_i, b_i, math.sqrt(obj.weight))
                scale = 1.0  # the rows stacked so far are scaled already
            name = "+".join(obj.name for obj, _, _ in parts)
            out.append(LeastSquaresLevel(A, b, name, k))
        return out, primary

    def as_table(self) -> dict:
        """A JSON-able description of a stack built in Python (the run's metadata, the
        recording), as :meth:`StackSpec.as_table` gives a declared one's: each element's
        name and class, an objective's weight."""

        def one(e, objective: bool) -> dict:
            d = {"name": e.name, "type": type(e).__name__}
            return d | ({"weight": e.weight} if objective else {})

        return {
            "levels": [[one(o, True) for o in lv] for lv in self.levels],
            "constraints": [one(c, False) for c in self.constraints],
            "declared": True,
        }


@kernel((M, V, F8, M, V, F8))
def _stack_scaled(A_1, b_1, s_1, A_2, b_2, s_2):  # pragma: no cover - compiled
    """([s_1 A_1; s_2 A_2], [s_1 b_1; s_2 b_2]) in one compiled call (np.vstack's and
    np.concatenate's numbers)."""
    m_1, m_2 = A_1.shape[0], A_2.shape[0]
    A = np.empty((m_1 + m_2, A_1.shape[1]))
    b = np.empty(m_1 + m_2)
    for i in range(m_1):
        for j in range(A.shape[1]):
            A[i, j] = s_1 * A_1[i, j]
        b[i] = s_1 * b_1[i]
    for i in range(m_2):
        for j in range(A.shape[1]):
            A[m_1 + i, j] = s_2 * A_2[i, j]
        b[m_1 + i] = s_2 * b_2[i]
    return A, b
