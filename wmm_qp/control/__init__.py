"""The control library: the stack (objectives in strict levels, constraints on all), the
controllers that solve it (``hqp``, ``wqp``) and the paper's baseline (``pinv``), the QP
backends, FEAE and the admittance filter.

    from wmm_qp.control import make_controller
    ctrl = make_controller(cfg, feae_cfg, robot, dt_s)      # or with stack=StackSpec
    out = ctrl.step(q, dx_r, f_ext_world_n)                 # ControlOutput

The submodules are imported when first used (``wmm_qp.control.config`` alone loads no
solver, no robot model).
"""

from wmm_qp.lazy import lazy

__getattr__, __all__ = lazy(
    __name__,
    {
        "CONTROLLERS": "wmm_qp.control.config",
        "ControllerConfig": "wmm_qp.control.config",
        "Controller": "wmm_qp.control.controller",
        "ControlOutput": "wmm_qp.control.controller",
        "StackController": "wmm_qp.control.hqp",
        "PinvController": "wmm_qp.control.pinv",
        "make_controller": "wmm_qp.control.factory",
        "available": "wmm_qp.control.registry",
        "lookup": "wmm_qp.control.registry",
        "register_constraint": "wmm_qp.control.registry",
        "register_objective": "wmm_qp.control.registry",
        "unregister": "wmm_qp.control.registry",
        "ElementSpec": "wmm_qp.control.stack_spec",
        "StackSpec": "wmm_qp.control.stack_spec",
        "build_stack": "wmm_qp.control.stack_spec",
        "default_stack": "wmm_qp.control.stack_spec",
        "parse_stack": "wmm_qp.control.stack_spec",
        "resolve_stack": "wmm_qp.control.stack_spec",
        "stack_for": "wmm_qp.control.stack_spec",
        "Configuration": "wmm_qp.control.configuration",
        "StackSolution": "wmm_qp.control.solve",
        "solve_stack": "wmm_qp.control.solve",
    },
)
