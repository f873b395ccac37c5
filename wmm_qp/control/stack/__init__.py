"""The stack: objectives in strict levels, constraints on every level.

    from wmm_qp.control.stack import Stack, Objective, Constraint, register_objective

Names are imported on first use: the interfaces (``objective``, ``constraint``) import
nothing of the built-in elements, which import the interfaces.
"""

from wmm_qp.lazy import lazy

__getattr__, __all__ = lazy(
    __name__,
    {
        "BoundAssembler": "wmm_qp.control.stack.bounds",
        "BoundSet": "wmm_qp.control.stack.bounds",
        "reachable_previous": "wmm_qp.control.stack.bounds",
        "ADMIT_PREVIOUS": "wmm_qp.control.stack.constraint",
        "NO_WORSE": "wmm_qp.control.stack.constraint",
        "Constraint": "wmm_qp.control.stack.constraint",
        "Inequalities": "wmm_qp.control.stack.constraint",
        "Names": "wmm_qp.control.stack.constraint",
        "NoOptions": "wmm_qp.control.stack.objective",
        "Objective": "wmm_qp.control.stack.objective",
        "BuildContext": "wmm_qp.control.stack.context",
        "available": "wmm_qp.control.stack.registry",
        "lookup": "wmm_qp.control.stack.registry",
        "register_constraint": "wmm_qp.control.stack.registry",
        "register_objective": "wmm_qp.control.stack.registry",
        "unregister": "wmm_qp.control.stack.registry",
        "ElementSpec": "wmm_qp.control.stack.spec",
        "StackSpec": "wmm_qp.control.stack.spec",
        "build_stack": "wmm_qp.control.stack.spec",
        "default_stack": "wmm_qp.control.stack.spec",
        "stack_for": "wmm_qp.control.stack.spec",
        "parse_stack": "wmm_qp.control.stack.spec",
        "Stack": "wmm_qp.control.stack.stack",
    },
)
