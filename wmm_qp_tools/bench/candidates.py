"""What the bench times per tick: the loop's tick, its phases, our stack and mink on the
peers' problems, and daqp's calls alone (the floor)."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from wmm_qp_tools.bench.stats import stats_us
from wmm_qp_tools.bench.workload import CONTROL_DT_S, Scenario

PHASES = (
    "observer",
    "admittance_reference",
    "kinematics",
    "torque_derivative",
    "feae",
    "bounds",
    "objectives",
    "solve",
    "rest",
    "total",
)


class Candidate:
    """Something timed per tick: ``run(k)`` works on tick k of the replay;
    ``block_start`` resets what must not carry over between passes (untimed)."""

    def __init__(self, name: str, group: str) -> None:
        self.name, self.group = name, group
        self.samples_ns: list[int] = []
        self.cold_ns: list[int] = []
        self.error: str | None = None
        self.truncated = False
        self.statuses: dict[str, int] = {}

    def block_start(self) -> None:
        pass

    def run(self, k: int) -> None:
        raise NotImplementedError

    def extra(self) -> dict[str, Any]:
        return {"statuses": dict(self.statuses)} if self.statuses else {}

    def count(self, status: str) -> None:
        self.statuses[status] = self.statuses.get(status, 0) + 1

    def reset_counts(self) -> None:
        """Forget the counters (after the untimed warm-up round)."""
        self.statuses = {}


class PipelineTick(Candidate):
    """The loop's tick (``Pipeline.control_tick``) on the replayed readings, one pipeline
    per scenario, built anew at each pass so that every pass solves the same problems."""

    def __init__(
        self,
        name,
        group,
        workload: list[Scenario],
        robot,
        controller: dict,
        backend_factory: Callable | None = None,
    ) -> None:
        super().__init__(name, group)
        self.workload, self.robot, self.controller = workload, robot, controller
        self.backend_factory = backend_factory
        self.index = [(s, i) for s, sc in enumerate(workload) for i in range(len(sc.readings))]
        self.block_start()

    def _pipeline(self, scenario: Scenario):
        from wmm_qp.runtime.pipeline import Pipeline
        from wmm_qp.sim.replay import ReplayPlant

        task = scenario.task.with_overrides(controller=self.controller)
        backend = self.backend_factory() if self.backend_factory is not None else None
        plant = ReplayPlant(scenario.readings, scenario.truths)
        return Pipeline(task, self.robot, plant=plant, backend=backend)

    def block_start(self) -> None:
        self.pipes = [self._pipeline(s) for s in self.workload]

    def run(self, k: int) -> None:
        s, i = self.index[k % len(self.index)]
        pipe = self.pipes[s]
        _, _, step, _ = pipe.control_tick(i)
        pipe.plant.step()
        self.count(step.status)


class _Probe:
    """Exclusive wall time of wrapped calls during one tick (ns): a call's time less the
    time of the wrapped calls nested in it."""

    def __init__(self) -> None:
        self.t: dict[str, int] = {}
        self._stack: list[int] = []

    def wrap(self, obj: Any, attr: str, key: str) -> None:
        fn = getattr(obj, attr)
        t, stack, clock = self.t, self._stack, time.perf_counter_ns

        def timed(*args, **kwargs):
            stack.append(0)
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                elapsed = clock() - t0
                nested = stack.pop()
                t[key] = t.get(key, 0) + elapsed - nested
                if stack:
                    stack[-1] += elapsed

        setattr(obj, attr, timed)  # on the instance: the class is untouched


class ProbedPipelineTick(PipelineTick):
    """``PipelineTick`` with the pipeline's and the controller's calls wrapped."""

    def block_start(self) -> None:
        super().block_start()
        self.probe = p = _Probe()
        if not hasattr(self, "phase_ns"):
            self.phase_ns: dict[str, list[int]] = {name: [] for name in PHASES}
        for pipe in self.pipes:
            c = pipe.controller
            p.wrap(pipe, "_estimate", "observer")
            p.wrap(pipe.admittance, "next", "admittance_reference")
            p.wrap(pipe.reference, "twist_at", "admittance_reference")
            p.wrap(c.kinematics, "jacobian", "kinematics")
            p.wrap(c.kinematics, "gravity", "kinematics")
            p.wrap(c.kinematics, "static_torque_derivative", "torque_derivative")
            if c.feae is not None:  # a stack without FEAE
                p.wrap(c.feae, "evaluate", "feae")
            p.wrap(c.assembler, "assemble", "bounds")
            p.wrap(c.stack, "level_rows", "objectives")
            p.wrap(c.backend, "solve_hierarchy", "solve")
            p.wrap(c.backend, "solve", "solve")

    def run(self, k: int) -> None:
        t = self.probe.t
        t.clear()
        t0 = time.perf_counter_ns()
        super().run(k)
        total = time.perf_counter_ns() - t0
        ph = self.phase_ns
        for name in PHASES[:-2]:
            ph[name].append(t.get(name, 0))
        ph["rest"].append(total - sum(t.values()))
        ph["total"].append(total)

    def extra(self) -> dict[str, Any]:
        return super().extra() | {"phases": {n: stats_us(v) for n, v in self.phase_ns.items()}}

    def reset_counts(self) -> None:
        super().reset_counts()
        for v in self.phase_ns.values():
            v.clear()


def peer_stack(kind: str):
    """The peers' problem as a stack: the end effector, then ||dq||^2 (one weighted level
    for wqp), with joint position, joint speed and wheel-speed bounds."""
    from wmm_qp.control.config import EE_SHARED_LEVEL_WEIGHT
    from wmm_qp.control.stack_spec import ElementSpec, StackSpec, default_stack

    d = default_stack("hqp")
    ee, feae = ElementSpec("ee_velocity", "ee_velocity"), ElementSpec("feae", "feae")
    if kind == "wqp":
        levels = ((dataclasses.replace(ee, weight=EE_SHARED_LEVEL_WEIGHT), feae),)
    else:
        levels = ((ee,), (feae,))
    return StackSpec(levels, d.constraints[:3])


class PeerProblem(Candidate):
    """Our stack on the peers' problem (``peer_stack``): reference (eq. 3) to the tick's
    target, then ``controller.step``, no force, FEAE off."""

    def __init__(self, name, group, robot, targets, kind: str, solver: str) -> None:
        super().__init__(name, group)
        from wmm_qp.control.objectives import EndEffectorVelocity
        from wmm_qp.testing import make

        self.targets = targets
        self.controller = make(
            kind,
            robot=robot,
            solver=solver,
            stack=peer_stack(kind),
            feae={"enabled": False},
            dt_s=CONTROL_DT_S,
        )
        self.reference = EndEffectorVelocity(robot)
        self.robot = robot
        self.f0 = np.zeros(3)

    def run(self, k: int) -> None:
        q, (x_d, R_d) = self.targets[k % len(self.targets)]
        self.reference.set_target(x_d, R_d)
        dx_r = self.reference.twist_at(*self.robot.fk(q))
        step = self.controller.step(q, dx_r, self.f0)
        self.count(step.status)
        self.dq = step.dq


def mink_params(robot, solver: str) -> dict:
    """``MinkTick``'s parameters from the controller's defaults (JSON-ready)."""
    from wmm_qp.control.config import EE_SHARED_LEVEL_WEIGHT
    from wmm_qp.control.constraints import JointPositionLimit
    from wmm_qp.control.objectives import EndEffectorVelocity

    cfg, limit = EndEffectorVelocity.Options(), JointPositionLimit.Options()
    return {
        "dt_s": CONTROL_DT_S,
        "K_x": cfg.K_x,
        "w_task": EE_SHARED_LEVEL_WEIGHT,
        "limit_gain": limit.gain,
        "limit_margin_rad": limit.margin_rad,
        "dq_max": {
            k: float(v)
            for k, v in zip(robot.params.arm_joints, robot.params.dq_max_rad_s, strict=True)
        },
        "mink_solver": solver,
    }


class MinkSolveIk(Candidate):
    """mink's own tick (``peer_script.MinkTick``) on the replayed targets."""

    def __init__(self, name, group, robot, targets, solver: str) -> None:
        super().__init__(name, group)
        from wmm_qp_tools.bench.peer_script import MinkTick

        self.targets = targets
        self.tick = MinkTick(
            robot.mj_model, robot.q0, robot.params.ee_frame, mink_params(robot, solver), solver
        )
        self.se3 = self.tick.targets([x for _, (x, _) in targets], [R for _, (_, R) in targets])

    def run(self, k: int) -> None:
        self.tick(self.targets[k % len(self.targets)][0], self.se3[k % len(self.se3)])

    def extra(self) -> dict[str, Any]:
        return {"failures": self.tick.failures}

    def reset_counts(self) -> None:
        super().reset_counts()
        self.tick.failures = 0


def recording_daqp():
    """A daqp-hier backend that keeps the arguments of every daqp call (for the floor)."""
    from wmm_qp.control.qp.daqp_hierarchical import DaqpHierarchicalBackend

    class Recording(DaqpHierarchicalBackend):
        calls: list = []

        def call(self, H, f, A, bu, bl, sense, **kwargs):
            arrays = tuple(None if a is None else a.copy() for a in (H, f, A, bu, bl, sense))
            Recording.calls.append((*arrays, {**self.settings, **kwargs}))
            return super().call(H, f, A, bu, bl, sense, **kwargs)

    return Recording


class DaqpFloor(Candidate):
    """daqp's calls alone (``daqp.solve``, the backend's settings) on the arrays an
    hqp/daqp-hier pass handed it, one recorded tick per bench tick (a tick with a recovery
    level, or one solved by the sequential levels where the prioritised call failed, made
    several)."""

    def __init__(self, name, group, calls: list[list[tuple]]) -> None:
        super().__init__(name, group)
        import daqp

        if not any(calls):
            raise RuntimeError("the floor recorded no daqp call (the backend's hook moved?)")
        self.daqp, self.calls = daqp, calls

    def run(self, k: int) -> None:
        for H, f, A, bu, bl, sense, kw in self.calls[k % len(self.calls)]:
            self.daqp.solve(H, f, A, bu, bl, sense, **kw)
