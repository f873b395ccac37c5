"""The stack: objectives in strict levels, constraints on every level.

from wmm_qp.control.stack import Stack, Objective, Constraint, register_objective
"""

from wmm_qp.control.stack.bounds import BoundAssembler, BoundSet, reachable_previous
from wmm_qp.control.stack.constraint import (
    ADMIT_PREVIOUS,
    NO_WORSE,
    Constraint,
    Inequalities,
    Names,
)
from wmm_qp.control.stack.objective import NoOptions, Objective
from wmm_qp.control.stack.registry import (
    BuildContext,
    available,
    lookup,
    register_constraint,
    register_objective,
    unregister,
)
from wmm_qp.control.stack.spec import (
    ElementSpec,
    StackSpec,
    build_stack,
    default_stack,
    parse_stack,
)
from wmm_qp.control.stack.stack import Stack

__all__ = [
    "ADMIT_PREVIOUS",
    "NO_WORSE",
    "BoundAssembler",
    "BoundSet",
    "BuildContext",
    "Constraint",
    "ElementSpec",
    "Inequalities",
    "Names",
    "NoOptions",
    "Objective",
    "Stack",
    "StackSpec",
    "available",
    "build_stack",
    "default_stack",
    "lookup",
    "parse_stack",
    "reachable_previous",
    "register_constraint",
    "register_objective",
    "unregister",
]
