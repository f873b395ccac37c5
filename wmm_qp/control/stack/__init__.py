"""The stack: objectives in strict levels, constraints on every level.

    from wmm_qp.control.stack import Stack, Objective, Constraint

Names are imported on first use: the interfaces (``objective``, ``constraint``) import
nothing of the built-in elements, which import the interfaces. The stack as data and the
registry of types by name sit above the elements: :mod:`wmm_qp.control.stack_spec`,
:mod:`wmm_qp.control.registry` (both exported by :mod:`wmm_qp.control`).
"""

from wmm_qp.lazy import lazy

__getattr__, __all__ = lazy(
    __name__,
    {
        "BoundAssembler": "wmm_qp.control.stack.bounds",
        "BoundSet": "wmm_qp.control.stack.bounds",
        "ADMIT_PREVIOUS": "wmm_qp.control.stack.constraint",
        "NO_WORSE": "wmm_qp.control.stack.constraint",
        "Constraint": "wmm_qp.control.stack.constraint",
        "Inequalities": "wmm_qp.control.stack.constraint",
        "Names": "wmm_qp.control.stack.constraint",
        "NoOptions": "wmm_qp.control.stack.objective",
        "Objective": "wmm_qp.control.stack.objective",
        "BuildContext": "wmm_qp.control.stack.context",
        "Stack": "wmm_qp.control.stack.stack",
    },
)
