"""What a researcher's own tests use: build a controller (its stack), step it once at a
configuration with a force, compare it with the paper's eq. 2, run a task headless.

    from wmm_qp.testing import make, command_at, eq2, run_headless

    ctrl = make("hqp", solver="daqp-hier", stack=my_stack)    # a StackSpec, or None
    out = command_at(ctrl, q, dx_r, f_ext_world_n)            # ControlOutput, from rest
    assert no_bound_active(out)
    np.testing.assert_allclose(out.dq, eq2(ctrl, q, dx_r, f_ext_world_n), atol=1e-6)

The same as pytest fixtures (registered as a plugin when wmm_qp is installed):
``wmm_robot``, ``wmm_controller``, ``wmm_run`` (see :mod:`wmm_qp.testing.plugin`). This
module is the stable surface the project's own tests use too.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wmm_qp.control.config import ControllerConfig
from wmm_qp.control.controller import Controller, ControlOutput
from wmm_qp.control.feae import FeaeConfig
from wmm_qp.control.stack_spec import StackSpec

if TYPE_CHECKING:
    from wmm_qp.control.stack import Stack

DT_S = 0.01


def make(
    kind: str = "hqp",
    *,
    robot=None,
    solver: str | None = None,
    stack: StackSpec | Stack | dict | None = None,
    feae: FeaeConfig | dict | None = None,
    dt_s: float = DT_S,
    backend=None,
    obstacles: tuple = (),
    **options: Any,
) -> Controller:
    """A controller of ``kind`` (pinv, hqp, wqp) on ``robot`` (default: the project's
    robot). ``solver``: a backend name; ``stack``: a StackSpec, a ``[stack]`` table as
    a dict, or a built Stack (e.g. of mink tasks and limits; default: the stack the
    [controller] options describe); ``feae``: FeaeConfig
    or a dict of [feae] options; ``backend``: a QpBackend object instead of ``solver``'s;
    ``obstacles``: :class:`wmm_qp.robot.obstacle.Obstacle` s around the robot (for the
    ``collision`` constraint); ``options``: [controller] options, validated like a task
    file's."""
    from wmm_qp.control.factory import make_controller
    from wmm_qp.control.stack_spec import parse_stack
    from wmm_qp.options import from_table
    from wmm_qp.robot import RobotModel

    table = {"kind": kind, **options}
    if solver is not None:
        table["solver"] = solver
    cfg = from_table(ControllerConfig, table, path="<testing.make>", prefix="controller")
    if isinstance(feae, dict):
        feae = from_table(FeaeConfig, feae, path="<testing.make>", prefix="feae")
    if isinstance(stack, dict):
        stack = parse_stack(stack, "<testing.make>")
    robot = robot or RobotModel()
    return make_controller(
        cfg, feae or FeaeConfig(), robot, dt_s, stack=stack, backend=backend, obstacles=obstacles
    )


def command_at(
    ctrl: Controller,
    q: np.ndarray,
    dx_r: np.ndarray | None = None,
    f_ext_world_n: np.ndarray | None = None,
    *,
    fresh: bool = True,
) -> ControlOutput:
    """One tick at q with the reference twist dx_r (6; default: zero) and the force on the
    robot f_ext (3, N, world; default: zero). ``fresh``: from rest (``ctrl.reset()``
    first), so the result depends on these arguments only."""
    if fresh:
        ctrl.reset()
    dx_r = np.zeros(6) if dx_r is None else np.asarray(dx_r, dtype=float)
    f = np.zeros(3) if f_ext_world_n is None else np.asarray(f_ext_world_n, dtype=float)
    return ctrl.step(np.asarray(q, dtype=float), dx_r, f)


def eq2(
    ctrl: Controller,
    q: np.ndarray,
    dx_r: np.ndarray | None = None,
    f_ext_world_n: np.ndarray | None = None,
) -> np.ndarray:
    """The paper's eq. 2 at q, dq = J+ dx_r + (I - J+ J) dq_N, with the controller's own
    model, FEAE (dq_N of eq. 30, from rest) and arm velocity weight (a weighted
    pseudoinverse when it is not 1)."""
    from wmm_qp.control.pinv import PinvController

    ref = PinvController(ctrl.cfg, ctrl.feae_cfg, ctrl.robot, ctrl.dt_s, stack=ctrl.spec)
    return command_at(ref, q, dx_r, f_ext_world_n).dq


def no_bound_active(out: ControlOutput) -> bool:
    """Whether the command touches no bound (so a strict QP must equal eq. 2)."""
    return out.status == "ok" and not out.active_bounds


def random_configuration(robot, rng: np.random.Generator, base_m: float = 2.0) -> np.ndarray:
    """A random q inside the joint limits (continuous joints in [-pi, pi], the base within
    +-base_m of the origin, any heading)."""
    lo = np.where(np.isfinite(robot.q_lower), robot.q_lower, -np.pi)
    hi = np.where(np.isfinite(robot.q_upper), robot.q_upper, np.pi)
    q = rng.uniform(lo, hi)
    q[:2] = rng.uniform(-base_m, base_m, size=2)
    return q


def run_headless(task: str | Path | Any, **overrides: Any) -> dict[str, Any]:
    """Run a task (a path or a Task) without recording; its metrics (the keys of
    ``wmm-qp run --json``). ``overrides``: as ``Task.with_overrides``, e.g.
    ``controller={"kind": "pinv"}, duration_s=2.0``."""
    from wmm_qp.runtime import run_task
    from wmm_qp.task import load_task

    if isinstance(task, (str, Path)):
        task = load_task(task)
    if overrides:
        task = task.with_overrides(**overrides)
    return run_task(task).metrics


__all__ = [
    "DT_S",
    "command_at",
    "eq2",
    "make",
    "no_bound_active",
    "random_configuration",
    "run_headless",
]
