"""Per-tick latency benchmark: ``wmm-qp bench``.

One run, one machine, every candidate interleaved:

- the workload: sensor readings recorded from real closed-loop runs of the bench task at
  1 kHz (MuJoCo plant, hqp on daqp-hier): from its start (the FEAE configuration) with a
  push and the 31 N payload brought into the first second, and from q0 with a 10 N
  payload and a push (joint 2 near its headroom). Replayed in order, so every
  candidate sees the same readings, hence the same force estimates and references;
- ``full_tick``: the loop's own tick (``Pipeline.control_tick``: guard, observer,
  admittance, reference, controller, command; what a run's ``tick_time_us`` times) of
  ``pinv`` and of ``hqp`` and ``wqp`` on every installed backend, over a replay plant;
- ``phases``: the ``hqp`` tick split into observer, admittance and reference,
  kinematics, static-torque derivative, FEAE, bounds, objectives, solve and the rest
  (the pipeline's and the controller's own calls wrapped on the instance, time
  exclusive of the wrapped calls nested in them);
- ``single_level``: mink's ``solve_ik`` (FrameTask + PostureTask, ConfigurationLimit,
  VelocityLimit; daqp and proxqp) against our stack on the peers' problems: ``peer2``
  the strict two-level one (end effector, then ||dq||^2) and ``wqp`` the weighted one,
  both with joint position, speed and wheel-speed bounds, from q to dq;
- ``floor``: daqp's hierarchical call alone on the arrays the hqp/daqp-hier tick handed it
  (what the tick costs beyond the QP);
- ``peer_env`` (``--peer-env DIR``): PlaCo's kinematics solver on the peers' strict
  two-level problem, and mink's ``solve_ik`` again as the yardstick, timed in another
  environment (PlaCo pins pinocchio 3.x) by ``bench_peer.py``; their passes take their
  places in the same random rounds (the two processes alternate, never time at once),
  and ``peer_commands`` compares PlaCo's dq with peer2/daqp-hier's tick by tick;
- ``rtf``: the closed-loop real-time factor of the task at 1 kHz, recording on and off;
- ``long_ticks``: consecutive ``hqp`` full ticks, counting those over 1 ms (of wall time,
  and of the thread's own CPU time: the rest waited for a core).

Timing: ``time.perf_counter_ns`` around each tick; candidates run in rounds, each round
one pass over the replay, in a random order drawn anew each round (a fixed order biases
the candidates by their place in it); the first tick of a candidate's pass follows
another library's work and is cold for every library: it is reported apart (``cold``)
and left out of the warm statistics. One untimed warm-up round; ``gc.collect()`` before
and the collector off during every timed pass (not in ``long_ticks``, which measures the
loop as it runs, collector on, and counts the ticks a collection fell into).
"""

from __future__ import annotations

import dataclasses
import gc
import os
import platform
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from wmm_qp.paths import PROJECT_DIR, TASKS_DIR
from wmm_qp.runtime.heap import frozen_heap

DEFAULT_TASK = TASKS_DIR / "admittance_feae.toml"
CONTROL_DT_S = 0.001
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
TARGETS = {
    "hqp_over_mink_median": 1.0,
    "peer2_over_mink_median": 0.5,
    "warm_p99_over_median": 2.0,
    "long_ticks_over_1ms": 0,
    "rtf_recording_on": 5.0,
}


# ---- statistics ----------------------------------------------------------------------
def stats_us(samples_ns: np.ndarray | list[int]) -> dict[str, float]:
    """Median, p99, max and mean (us) of tick durations given in ns."""
    a = np.asarray(samples_ns, dtype=float) / 1e3
    if a.size == 0:
        nan = float("nan")
        return {"n": 0, "median_us": nan, "p99_us": nan, "max_us": nan, "mean_us": nan}
    return {
        "n": int(a.size),
        "median_us": float(np.median(a)),
        "p99_us": float(np.percentile(a, 99)),
        "max_us": float(np.max(a)),
        "mean_us": float(np.mean(a)),
    }


# ---- the workload ----------------------------------------------------------------------
@dataclasses.dataclass
class Scenario:
    """Readings (and truths) recorded from a closed-loop run of ``task``."""

    name: str
    task: Any
    readings: list
    truths: list


class _Capture:
    """A plant wrapper that keeps every reading it hands out and the truth after it."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.readings: list = []
        self.truths: list = []

    def read(self):
        r = self.inner.read()
        self.readings.append(r)
        self.truths.append(self.inner.truth())
        return r

    def __getattr__(self, name: str):
        return getattr(self.inner, name)


def bench_scenarios(task, seconds: float) -> list[tuple[str, Any]]:
    """The two runs the readings come from (tasks, at 1 kHz)."""
    from wmm_qp.sim.forces import ForceSchedule, ForceSegment

    T = float(seconds)
    loaded = ForceSchedule(
        [
            ForceSegment(0.05 * T, 0.6 * T, (0.0, 10.9, 0.0), ramp_s=0.1 * T, kind="user"),
            ForceSegment(0.3 * T, T + 1.0, (0.0, 0.0, -31.0), ramp_s=0.1 * T, kind="payload"),
        ]
    )
    # q0 carries 10 N without reconfiguring (its joint 2 is at 26 Nm of 40 unloaded)
    q0_load = ForceSchedule(
        [
            ForceSegment(0.05 * T, T + 1.0, (0.0, 0.0, -10.0), ramp_s=0.2 * T, kind="payload"),
            ForceSegment(0.3 * T, 0.9 * T, (8.0, -6.0, 0.0), ramp_s=0.1 * T, kind="user"),
        ]
    )
    at_1khz = {"control_dt_s": CONTROL_DT_S, "plant": {"physics_dt_s": CONTROL_DT_S}}
    base = task.with_overrides(duration_s=T, **at_1khz)
    return [
        ("task_start", base.with_overrides(forces=loaded)),
        ("q0_loaded", base.with_overrides(forces=q0_load, q0=base_q0(task))),
    ]


def base_q0(task) -> np.ndarray:
    from wmm_qp.robot import RobotParams

    return RobotParams.load(task.robot_file).configuration("q0")


def record_workload(task, robot, seconds: float = 1.0) -> list[Scenario]:
    """Run each bench scenario closed loop (hqp on daqp-hier) and keep its readings."""
    from wmm_qp.records.runlog import RunLog
    from wmm_qp.runtime.pipeline import Pipeline
    from wmm_qp.sim import make_plant

    out = []
    for name, t in bench_scenarios(task, seconds):
        t = t.with_overrides(controller={"kind": "hqp", "solver": "daqp-hier"})
        capture = _Capture(make_plant(t, robot=robot))
        pipe = Pipeline(t, robot, plant=capture)
        log = RunLog(capacity=t.n_ticks)
        for i in range(t.n_ticks):
            pipe.tick(i, log)
        out.append(Scenario(name, t, capture.readings, capture.truths))
    return out


# ---- candidates ------------------------------------------------------------------------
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
            p.wrap(pipe.reference, "twist", "admittance_reference")
            p.wrap(c.kinematics, "jacobian", "kinematics")
            p.wrap(c.kinematics, "gravity", "kinematics")
            p.wrap(c.kinematics, "static_torque_derivative", "torque_derivative")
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


def _targets(workload: list[Scenario], robot) -> list[tuple[np.ndarray, Any]]:
    """Per replayed tick: q and an end-effector target 1 cm and 2 degrees off its pose."""
    import pinocchio as pin

    rng = np.random.default_rng(0)
    out = []
    for s in workload:
        for r in s.readings:
            x, R = robot.fk(r.q)
            x_off = rng.normal(0.0, 0.01 / np.sqrt(3), 3)
            rot = pin.exp3(rng.normal(0.0, np.deg2rad(2.0) / np.sqrt(3), 3))
            out.append((r.q, (x + x_off, rot @ R)))
    return out


def peer_stack(kind: str):
    """The peers' problem as a stack: the end effector, then ||dq||^2 (one weighted level
    for wqp), with joint position, joint speed and wheel-speed bounds."""
    from wmm_qp.control.config import EE_SHARED_LEVEL_WEIGHT
    from wmm_qp.control.stack import ElementSpec, StackSpec, default_stack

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
        from wmm_qp.control.reference import EndEffectorReference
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
        self.reference = EndEffectorReference(robot, 10.0, 10.0)
        self.f0 = np.zeros(3)

    def run(self, k: int) -> None:
        q, (x_d, R_d) = self.targets[k % len(self.targets)]
        dx_r = self.reference.twist(q, x_d, R_d=R_d)
        step = self.controller.step(q, dx_r, self.f0)
        self.count(step.status)
        self.dq = step.dq


def mink_params(robot, solver: str) -> dict:
    """``MinkTick``'s parameters from the controller's defaults (JSON-ready)."""
    from wmm_qp.control.config import EE_SHARED_LEVEL_WEIGHT, ControllerConfig
    from wmm_qp.control.constraints import JointPositionLimit

    cfg, limit = ControllerConfig(), JointPositionLimit.Options()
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
    """mink's own tick (``bench_peer.MinkTick``) on the replayed targets."""

    def __init__(self, name, group, robot, targets, solver: str) -> None:
        super().__init__(name, group)
        from wmm_qp.apps.bench_peer import MinkTick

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


# ---- the peer environment (PlaCo) ------------------------------------------------------
PEER_PACKAGES = ("placo", "mink", "daqp", "qpsolvers", "mujoco")


def ensure_peer_env(path: Path, python: str, say: Callable[[str], None]) -> Path:
    """The peer environment's interpreter, the environment created first if it is not
    there (``python -m venv``, then pip: PlaCo, and mink, daqp, qpsolvers and mujoco at
    this environment's versions, so that mink is the same yardstick in both)."""
    import subprocess
    from importlib.metadata import PackageNotFoundError, version

    from wmm_qp.errors import WmmError

    exe = path / "bin" / "python"
    if exe.is_file():
        return exe
    pins = []
    for pkg in PEER_PACKAGES:
        try:
            pins.append(f"{pkg}=={version(pkg)}" if pkg != "placo" else pkg)
        except PackageNotFoundError:
            pins.append(pkg)
    say(f"creating the peer environment {path} ({python}; {' '.join(pins)})")
    for cmd in ([python, "-m", "venv", str(path)], [str(exe), "-m", "pip", "install", *pins]):
        try:
            done = subprocess.run(cmd, capture_output=True, text=True)
        except OSError as exc:
            raise WmmError(f"--peer-env: cannot run {cmd[0]}: {exc}") from None
        if done.returncode != 0:
            tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or [""]
            raise WmmError(f"--peer-env: {' '.join(cmd[:3])} failed: {tail[0]}")
    return exe


class PeerProcess:
    """The script ``bench_peer.py`` running in the peer environment on the bench's
    problem; one command at a time (the bench waits for each answer)."""

    def __init__(self, exe: Path, problem: Path) -> None:
        import subprocess

        from wmm_qp.apps import bench_peer

        self.proc = subprocess.Popen(
            [str(exe), bench_peer.__file__, str(problem)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )

    def ask(self, line: str) -> dict:
        import json

        from wmm_qp.errors import WmmError

        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        answer = self.proc.stdout.readline()
        if not answer:
            raise WmmError(f"the peer process ended (exit {self.proc.wait()}) on {line!r}")
        out = json.loads(answer)
        if "error" in out:
            raise WmmError(f"the peer process: {out['error']}")
        return out

    def close(self) -> None:
        import subprocess

        if self.proc.poll() is None:
            try:  # "quit" has no answer: the script ends
                self.proc.stdin.write("quit\n")
                self.proc.stdin.close()
            except (OSError, ValueError):  # it is gone already
                pass
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()


class RemoteTick(Candidate):
    """A tick timed in the peer process (``pass NAME N``): a whole pass at once."""

    def __init__(self, name, group, peer: PeerProcess, remote_name: str) -> None:
        super().__init__(name, group)
        self.peer, self.remote_name = peer, remote_name
        self.failures = 0

    def remote_pass(self, n: int) -> list[int]:
        answer = self.peer.ask(f"pass {self.remote_name} {n}")
        self.failures = answer["failures"][self.remote_name]
        return answer["ns"]

    def reset_counts(self) -> None:
        super().reset_counts()
        self._failures_before = self.failures

    def extra(self) -> dict[str, Any]:
        return {"failures": self.failures - getattr(self, "_failures_before", 0)}


def peer_problem_file(path: Path, robot, targets) -> dict[str, np.ndarray]:
    """Write the peers' problem (``bench_peer.write_problem``); returns its ticks."""
    from wmm_qp.apps.bench_peer import write_problem
    from wmm_qp.control.reference import EndEffectorReference

    reference = EndEffectorReference(robot, 10.0, 10.0)  # as PeerProblem's
    ticks = {
        "q": np.array([q for q, _ in targets]),
        "x_d": np.array([x for _, (x, _) in targets]),
        "R_d": np.array([R for _, (_, R) in targets]),
        "dx_r": np.array([reference.twist(q, x, R_d=R) for q, (x, R) in targets]),
    }
    params = mink_params(robot, "daqp")
    write_problem(path, str(robot.params.mjcf_path), robot.params.ee_frame, robot.q0, ticks, params)
    return ticks


def compare_commands(ours: list, theirs: list) -> dict[str, Any]:
    """How far the peer's dq is from ours, tick by tick: the median and max of
    |dq_peer - dq_ours| / max(|dq_ours|, 1e-9) (inf-norms), and how many ticks agree to
    1e-6 relative; ticks where either has no solution are counted apart."""
    rel, missing = [], 0
    for a, b in zip(ours, theirs, strict=True):
        if a is None or b is None:
            missing += 1
            continue
        a, b = np.asarray(a, float), np.asarray(b, float)
        rel.append(float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(a))), 1e-9)))
    r = np.asarray(rel)
    return {
        "ticks": len(ours),
        "compared": int(r.size),
        "no_solution": missing,
        "median_rel": float(np.median(r)) if r.size else float("nan"),
        "max_rel": float(np.max(r)) if r.size else float("nan"),
        "within_1e-6": int(np.count_nonzero(r <= 1e-6)),
    }


# ---- the timing loop -------------------------------------------------------------------
def time_rounds(
    candidates: list[Candidate],
    n_ticks_per_pass: int,
    n_ticks: int,
    progress: Callable[[str], None] | None = None,
    budget_s: float = 20.0,
    seed: int = 0,
) -> list[list[str]]:
    """Rounds of one pass per candidate over the replay, in a random order each round,
    until each has ``n_ticks`` warm ticks; one untimed warm-up round first. The first
    tick of every pass goes to ``cold_ns``. A candidate that raises is dropped (its error
    kept); one whose timed ticks add up to more than ``budget_s`` stops early
    (``truncated``). Returns the order of each round."""
    clock = time.perf_counter_ns
    rng = np.random.default_rng(seed)
    per_pass = max(1, n_ticks_per_pass - 1)
    n_rounds = max(1, -(-n_ticks // per_pass))
    n_pass = min(n_ticks_per_pass, n_ticks + 1)
    orders = []
    for r in range(n_rounds + 1):
        timed = r > 0
        if progress is not None and (r % 5 == 0 or r == n_rounds):
            progress(f"round {r}/{n_rounds}")
        order = [candidates[i] for i in rng.permutation(len(candidates))]
        orders.append([c.name for c in order])
        for c in order:
            if c.error is not None or c.truncated:
                continue
            c.block_start()
            gc.collect()
            gc.disable()
            try:
                if isinstance(c, RemoteTick):
                    ns = c.remote_pass(n_pass)
                    if timed:
                        c.cold_ns.append(ns[0])
                        c.samples_ns.extend(ns[1:])
                for k in range(0 if isinstance(c, RemoteTick) else n_pass):
                    t0 = clock()
                    c.run(k)
                    dt = clock() - t0
                    if timed:
                        (c.cold_ns if k == 0 else c.samples_ns).append(dt)
            except Exception as exc:  # a benchmark reports a broken candidate, no crash
                c.error = f"{type(exc).__name__}: {exc}"
            finally:
                gc.enable()
            if timed and sum(c.samples_ns) > budget_s * 1e9:
                c.truncated = True
        if r == 0:  # forget the warm-up's side effects on the counters
            for c in candidates:
                c.reset_counts()
    return orders


def long_ticks(candidate: Candidate, n_ticks: int) -> dict[str, Any]:
    """``n_ticks`` consecutive ticks, the garbage collector on over a frozen heap (as in
    the loop, :mod:`wmm_qp.runtime.heap`); the count over 1 ms, the worst, and how many
    of the slow ones a collection fell into, and how many took over 1 ms of the thread's
    own CPU time (the others waited for a core: on a shared machine, another process's
    time)."""
    clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns
    gc_ns: list[tuple[int, int]] = []
    starts: dict[int, int] = {}

    def on_gc(phase: str, info: dict) -> None:
        if phase == "start":
            starts[info["generation"]] = clock()
        else:
            gc_ns.append((starts.pop(info["generation"], clock()), clock()))

    times = np.zeros(n_ticks, dtype=np.int64)
    ends = np.zeros(n_ticks, dtype=np.int64)
    cpu = np.zeros(n_ticks, dtype=np.int64)
    gc.collect()
    gc.callbacks.append(on_gc)
    try:
        with frozen_heap():  # as the run loop does
            for i in range(n_ticks):
                c0 = cpu_clock()
                t0 = clock()
                candidate.run(i)
                t1 = clock()
                times[i], ends[i], cpu[i] = t1 - t0, t1, cpu_clock() - c0
    finally:
        gc.callbacks.remove(on_gc)
    slow = np.flatnonzero(times > 1_000_000)
    with_gc = sum(
        any(a < ends[i] and b > ends[i] - times[i] for a, b in gc_ns) for i in slow.tolist()
    )
    out = stats_us(times)
    out.update(
        {
            "candidate": candidate.name,
            "ticks": int(n_ticks),
            "over_1ms": int(slow.size),
            "over_1ms_during_gc": int(with_gc),
            "over_1ms_cpu": int(np.count_nonzero(cpu > 1_000_000)),
            "over_500us": int(np.count_nonzero(times > 500_000)),
            "worst_us": float(times.max() / 1e3) if n_ticks else float("nan"),
            "gc_collections": len(gc_ns),
            "statuses": dict(candidate.statuses),
        }
    )
    return out


def real_time_factor(task, seconds: float, recording: bool, robot) -> dict:
    """Run ``task`` at 1 kHz control and 1 kHz physics for ``seconds`` of simulated
    time; RTF = simulated / wall time, of the tick loop alone (first to last tick) and
    of the whole ``run_task`` call (set-up, recording close and metrics included)."""
    from wmm_qp.runtime import run_task

    t = task.with_overrides(
        control_dt_s=CONTROL_DT_S, duration_s=float(seconds), plant={"physics_dt_s": CONTROL_DT_S}
    )
    marks: dict[int, float] = {}

    def progress(i: int, n: int) -> None:
        if i == 1 or i == n:
            marks[i] = time.perf_counter()

    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "bench.rrd" if recording else None
        gc.collect()
        t0 = time.perf_counter()
        res = run_task(t, rrd_path=rrd, progress=progress, robot=robot)
        wall = time.perf_counter() - t0
        rrd_bytes = rrd.stat().st_size if rrd is not None and rrd.exists() else 0
    n = res.log.n
    loop_wall = marks.get(n, t0) - marks.get(1, t0)
    tick_us = np.asarray(res.log.data["tick_time_us"][:n], dtype=float)
    nan = float("nan")
    return {
        "recording": recording,
        "sim_s": n * CONTROL_DT_S,
        "ticks": int(n),
        "wall_s": wall,
        "rtf": (n * CONTROL_DT_S) / wall if wall > 0 else nan,
        "rtf_loop": (n - 1) * CONTROL_DT_S / loop_wall if loop_wall > 0 else nan,
        "tick_median_us": float(np.median(tick_us)) if n else nan,
        "rrd_bytes": int(rrd_bytes),
    }


# ---- the whole run ---------------------------------------------------------------------
def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for pkg in ("numpy", "mink", "mujoco", "pin", "proxsuite", "qpsolvers", "daqp", "rerun-sdk"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            pass
    return out


def _git() -> dict[str, Any]:
    """The commit and the uncommitted package files the run measured (if in a git tree)."""
    import subprocess

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(PROJECT_DIR), *args], capture_output=True, text=True, timeout=5
        ).stdout

    try:
        head = git("rev-parse", "--short", "HEAD").strip()
        dirty = git("status", "--porcelain", "wmm_qp").split("\n")
    except (OSError, subprocess.SubprocessError):
        return {}
    return {"commit": head, "uncommitted": [d[3:] for d in dirty if d.strip()]}


def _candidates(workload, robot, names: list[str]) -> list[Candidate]:
    targets = _targets(workload, robot)
    full: list[Candidate] = [PipelineTick("pinv", "full_tick", workload, robot, {"kind": "pinv"})]
    for kind in ("hqp", "wqp"):
        for s in names:
            ctl = {"kind": kind, "solver": s}
            full.append(PipelineTick(f"{kind}/{s}", "full_tick", workload, robot, ctl))
    probed = [
        ProbedPipelineTick(f"hqp/{s}", "phases", workload, robot, {"kind": "hqp", "solver": s})
        for s in names
    ]
    single: list[Candidate] = [
        MinkSolveIk(f"mink/{s}", "single_level", robot, targets, s) for s in ("daqp", "proxqp")
    ]
    for kind, label in (("hqp", "peer2"), ("wqp", "wqp")):
        single += [
            PeerProblem(f"{label}/{s}", "single_level", robot, targets, kind, s) for s in names
        ]
    return full + probed + single


def _floor_calls(workload, robot) -> list[list[tuple]]:
    """The daqp calls of one hqp/daqp-hier pass, grouped per tick."""
    cls = recording_daqp()
    tick = PipelineTick(
        "record",
        "floor",
        workload,
        robot,
        {"kind": "hqp", "solver": "daqp-hier"},
        backend_factory=cls,
    )
    per_tick = []
    for k in range(len(tick.index)):
        cls.calls = []
        tick.run(k)
        per_tick.append(cls.calls)
    return per_tick


def run_bench(
    ticks: int = 2000,
    long_ticks_n: int = 10000,
    rtf_seconds: float = 6.0,
    rtf_repeats: int = 2,
    replay_s: float = 1.0,
    budget_s: float = 20.0,
    seed: int = 0,
    task_path: str | Path = DEFAULT_TASK,
    solvers: list[str] | None = None,
    long_solver: str | None = None,
    progress: Callable[[str], None] | None = None,
    rtf_solver: str | None = None,
    peer_env: str | Path | None = None,
    peer_python: str = "python3.11",
) -> dict[str, Any]:
    """The whole benchmark; returns the JSON-ready result (times in us). ``rtf_solver``:
    the real-time factor also with the task's controller on this backend (the runs
    alternate with the task's own). ``peer_env``: PlaCo (and mink as the yardstick) timed
    in that environment (created with ``peer_python`` if missing), its passes in the same
    random rounds, and its commands compared with ours."""
    from wmm_qp.control.qp import available_solvers
    from wmm_qp.robot import RobotModel
    from wmm_qp.task import load_task

    say = progress or (lambda msg: None)
    # the peer environment first: a bad one fails before minutes of work
    exe = (
        ensure_peer_env(Path(peer_env).expanduser().resolve(), peer_python, say)
        if peer_env
        else None
    )
    task_file = load_task(task_path)  # read once: the file may change during a long run
    robot = RobotModel(task_file.robot_file)
    say(f"recording the workload: {replay_s:g} s of closed loop per scenario at 1 kHz")
    workload = record_workload(task_file, robot, replay_s)
    n_replay = sum(len(s.readings) for s in workload)
    installed = available_solvers()
    names = installed if solvers is None else [s for s in solvers if s in installed]
    candidates = _candidates(workload, robot, names)
    if "daqp-hier" in installed:
        candidates.append(DaqpFloor("daqp-hier", "floor", _floor_calls(workload, robot)))
    with tempfile.TemporaryDirectory(prefix="wmm_bench_") as tmp:
        peer = None
        if exe is not None:
            peer_targets = _targets(workload, robot)
            problem = peer_problem_file(Path(tmp) / "peer_problem.npz", robot, peer_targets)
            peer = PeerProcess(exe, Path(tmp) / "peer_problem.npz")
            candidates += [
                RemoteTick("placo@peer", "peer_env", peer, "placo"),
                RemoteTick("mink@peer/daqp", "peer_env", peer, "mink"),
            ]
        say(f"{len(candidates)} candidates x {ticks} ticks, a pass = {n_replay} replayed ticks")
        t_start = time.perf_counter()
        try:
            time_rounds(candidates, n_replay, ticks, progress=say, budget_s=budget_s, seed=seed)
            timed_s = time.perf_counter() - t_start
            peer_info = None
            if peer is not None:
                peer_info = _peer_commands(peer, problem, candidates, peer_targets)
        finally:
            if peer is not None:
                peer.close()
    result: dict[str, Any] = {
        "meta": _meta(ticks, n_replay, seed, task_path, names, timed_s, workload),
        **{g: _section(candidates, g) for g in ("full_tick", "single_level", "floor", "peer_env")},
        "phases": {
            n: e.pop("phases", {}) | {"_statuses": e.get("statuses", {})}
            for n, e in _section(candidates, "phases").items()
        },
    }
    if peer_info is not None:
        result["meta"]["peer_env"] = str(peer_env)
        result["peer_commands"] = peer_info
    result["long_ticks"] = _long(result, workload, robot, long_ticks_n, long_solver, say)
    result["rtf"] = _rtf(task_file, robot, rtf_seconds, rtf_repeats, rtf_solver, say)
    result["meta"]["loadavg_end"] = list(os.getloadavg())
    result["ratios"] = ratios(result)
    result["targets"] = targets(result)
    return result


def _peer_commands(peer: PeerProcess, problem: dict, candidates, targets) -> dict:
    """The peer environment's versions and its commands against ours: PlaCo against
    peer2/daqp-hier (the same two-level problem; ours also has the wheel-speed rows), the
    peer process's mink against this process's (the same library: equal). A peer tick
    that failed its timing (no PlaCo there) is left out."""
    by_name = {c.name: c for c in candidates}
    out: dict[str, Any] = {"versions": peer.ask("versions")}
    for remote, ours_name, key in (
        ("placo@peer", "peer2/daqp-hier", "placo_vs_peer2/daqp-hier"),
        ("mink@peer/daqp", "mink/daqp", "mink@peer_vs_mink"),
    ):
        theirs, ours = by_name.get(remote), by_name.get(ours_name)
        if theirs is None or ours is None or theirs.error or ours.error:
            continue
        dq = []
        for k in range(len(problem["q"])):
            if isinstance(ours, MinkSolveIk):
                dq.append(ours.tick(targets[k][0], ours.se3[k]))
            else:
                ours.run(k)
                dq.append(ours.dq.copy())
        out[key] = compare_commands(dq, peer.ask(f"commands {theirs.remote_name}")["dq"])
    return out


def _section(candidates: list[Candidate], group: str) -> dict[str, Any]:
    out = {}
    for c in candidates:
        if c.group != group:
            continue
        entry = stats_us(c.samples_ns)
        entry["cold"] = stats_us(c.cold_ns)
        entry.update(c.extra())
        if c.error:
            entry["error"] = c.error
        if c.truncated:
            entry["truncated"] = True
        out[c.name] = entry
    return out


def _meta(ticks, n_replay, seed, task_path, names, timed_s, workload) -> dict[str, Any]:
    return {
        "command_ticks": ticks,
        "replay_ticks": n_replay,
        "scenarios": [s.name for s in workload],
        "seed": seed,
        "task": str(task_path),
        "control_dt_s": CONTROL_DT_S,
        "solvers": names,
        "timed_rounds_s": timed_s,
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "loadavg_start": list(os.getloadavg()),
        "git": _git(),
        "versions": _versions(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }


def _long(result, workload, robot, n: int, solver: str | None, say) -> dict | None:
    """``n`` consecutive hqp ticks on the fastest hqp backend (or the one asked for)."""
    hqp = {k: e for k, e in result["full_tick"].items() if k.startswith("hqp/") and e["n"]}
    if solver is None and hqp:
        solver = min(hqp, key=lambda k: hqp[k]["median_us"]).split("/", 1)[1]
    if n <= 0 or solver is None:
        return None
    say(f"{n} consecutive hqp/{solver} ticks")
    cand = PipelineTick(f"hqp/{solver}", "long", workload, robot, {"kind": "hqp", "solver": solver})
    for k in range(len(cand.index)):  # warm-up: one pass
        cand.run(k)
    cand.statuses = {}
    return long_ticks(cand, n)


def _rtf(task_file, robot, seconds, repeats, other_solver, say) -> dict[str, Any]:
    """The closed-loop real-time factor, recording on and off alternately."""
    rtf: dict[str, Any] = {"task": str(task_file.path), "seconds": seconds, "runs": []}
    rtf["solver"] = task_file.controller.solver
    variants = [(None, task_file)]
    if other_solver is not None:
        other = task_file.with_overrides(controller={"solver": other_solver})
        variants.append((other_solver, other))
        rtf["other_solver"] = other_solver
    if seconds <= 0:
        return rtf
    try:
        for rep in range(repeats):
            for recording in (True, False):
                for solver, t in variants:
                    on = "on" if recording else "off"
                    say(f"RTF {seconds} s, recording {on}, {solver or 'task solver'} ({rep + 1})")
                    run = real_time_factor(t, seconds, recording, robot)
                    run["solver"], run["other"] = t.controller.solver, solver is not None
                    rtf["runs"].append(run)
    except Exception as exc:  # keep the tick timings of a long run whatever happens here
        rtf["error"] = f"{type(exc).__name__}: {exc}"
    for recording, key, other in (
        (True, "recording_on", False),
        (False, "recording_off", False),
        (True, "other_recording_on", True),
        (False, "other_recording_off", True),
    ):
        runs = [r for r in rtf["runs"] if r["recording"] is recording and r["other"] is other]
        if runs:
            rtf[key] = {
                k: float(np.median([r[k] for r in runs]))
                for k in ("rtf", "rtf_loop", "tick_median_us")
            }
    return rtf


def _median(section: dict, name: str) -> float:
    e = section.get(name)
    return float(e["median_us"]) if e and e.get("n") else float("nan")


def ratios(result: dict[str, Any]) -> dict[str, Any]:
    """Median ratios: each full tick / pinv; each hqp full tick, peer2 and wqp / mink's
    best (the faster of its daqp and proxqp); the floor / mink."""
    full, single = result["full_tick"], result["single_level"]
    pinv = _median(full, "pinv")
    mink = {n: _median(single, n) for n in single if n.startswith("mink/")}
    finite = {n: v for n, v in mink.items() if np.isfinite(v)}
    best_name = min(finite, key=finite.get) if finite else None
    best = finite[best_name] if best_name else float("nan")
    out: dict[str, Any] = {
        "mink_reference": best_name,
        "over_pinv": {},
        "hqp_over_mink": {},
        "peer2_over_mink": {},
        "wqp_over_mink": {},
        "floor_over_mink": {},
    }
    for n in full:
        out["over_pinv"][n] = _median(full, n) / pinv
        if n.startswith("hqp/"):
            out["hqp_over_mink"][n] = _median(full, n) / best
    for n in single:
        for prefix in ("peer2", "wqp"):
            if n.startswith(prefix + "/"):
                out[f"{prefix}_over_mink"][n] = _median(single, n) / best
    for n in result.get("floor", {}):
        out["floor_over_mink"][n] = _median(result["floor"], n) / best
    peer = result.get("peer_env") or {}
    if peer:
        # each library against the mink timed in its own process (the common yardstick)
        yard = _median(peer, "mink@peer/daqp")
        out["peer_env_over_its_mink"] = {n: _median(peer, n) / yard for n in peer}
        out["mink@peer_over_mink"] = yard / _median(single, "mink/daqp")
    return out


def _best(d: dict) -> tuple[str | None, float]:
    d = {k: v for k, v in d.items() if np.isfinite(v)}
    if not d:
        return None, float("nan")
    k = min(d, key=d.get)
    return k, d[k]


def targets(result: dict[str, Any]) -> dict[str, Any]:
    """The performance targets against this run, on the best backend for each."""
    r = result["ratios"]
    out: dict[str, Any] = {}
    for key, ratio in (
        ("hqp_over_mink_median", "hqp_over_mink"),
        ("peer2_over_mink_median", "peer2_over_mink"),
    ):
        name, v = _best(r[ratio])
        out[key] = {
            "target": TARGETS[key],
            "value": v,
            "candidate": name,
            "met": bool(v <= TARGETS[key]),
        }
    worst, where = 0.0, None
    for group in ("full_tick", "single_level", "floor"):
        for n, e in result.get(group, {}).items():
            if e.get("n") and e["p99_us"] / e["median_us"] > worst:
                worst, where = e["p99_us"] / e["median_us"], f"{group}:{n}"
    out["warm_p99_over_median"] = {
        "target": TARGETS["warm_p99_over_median"],
        "value": worst,
        "candidate": where,
        "met": bool(worst <= 2.0),
    }
    lt = result.get("long_ticks")
    if lt:
        out["long_ticks_over_1ms"] = {
            "target": 0,
            "value": lt["over_1ms"],
            "over_1ms_cpu": lt["over_1ms_cpu"],
            "ticks": lt["ticks"],
            "candidate": lt["candidate"],
            "met": lt["over_1ms"] == 0 and lt["ticks"] >= 100000,
        }
    on = result["rtf"].get("recording_on")
    if on:
        out["rtf_recording_on"] = {
            "target": TARGETS["rtf_recording_on"],
            "value": on["rtf"],
            "met": bool(on["rtf"] >= TARGETS["rtf_recording_on"]),
        }
    return out


# ---- the table -------------------------------------------------------------------------
def _row(name: str, e: dict, ratio: str = "", note: str = "") -> str:
    if e.get("error"):
        return f"  {name:<24} error: {e['error']}"
    if e.get("truncated"):
        note = f"(stopped after {e['n']} ticks: time budget) " + note
    cold = e.get("cold", {}).get("median_us", float("nan"))
    return (
        f"  {name:<24} {e['median_us']:9.1f} {e['p99_us']:9.1f} {e['max_us']:9.1f}"
        f" {cold:9.1f}  {ratio:<24} {note}"
    )


def _statuses(e: dict) -> str:
    st = {k: v for k, v in e.get("statuses", {}).items() if k != "ok" and v}
    text = " ".join(f"{k}={v}" for k, v in sorted(st.items()))
    return text or (f"failures={e['failures']}" if e.get("failures") else "")


def format_table(result: dict[str, Any]) -> str:
    """The human-readable tables (us)."""
    r, m = result["ratios"], result["meta"]
    head = f"  {'candidate':<24} {'median':>9} {'p99':>9} {'max':>9} {'cold':>9}  ratios (median)"
    lines = [
        f"wmm-qp bench: {m['replay_ticks']} replayed ticks ({', '.join(m['scenarios'])}),"
        f" {m['command_ticks']} warm ticks per candidate, 1 kHz, times in us",
        "",
        "full tick (guard, observer, admittance, reference, controller, command)",
        head,
    ]
    for n, e in result["full_tick"].items():
        parts = [f"/pinv {r['over_pinv'].get(n, float('nan')):.2f}"]
        if n in r["hqp_over_mink"]:
            parts.append(f"/mink {r['hqp_over_mink'][n]:.2f}")
        lines.append(_row(n, e, "  ".join(parts), _statuses(e)))
    lines += ["", f"the peers' problems (from q to dq); ratio to {r.get('mink_reference')}", head]
    for n, e in result["single_level"].items():
        key = "peer2_over_mink" if n.startswith("peer2") else "wqp_over_mink"
        ratio = f"/mink {r[key][n]:.2f}" if n in r.get(key, {}) else ""
        lines.append(_row(n, e, ratio, _statuses(e)))
    for n, e in result.get("floor", {}).items():
        lines += [
            "",
            "floor: the QP call alone on the hqp tick's arrays",
            head,
            _row(n, e, f"/mink {r['floor_over_mink'].get(n, float('nan')):.2f}"),
        ]
    if result.get("peer_env"):
        yard = "each / the mink in its process"
        lines += ["", f"the peer environment's process ({yard}; mink/daqp here = 1)", head]
        for n, e in result["peer_env"].items():
            ratio = f"/mink {r['peer_env_over_its_mink'].get(n, float('nan')):.2f}"
            lines.append(_row(n, e, ratio, _statuses(e)))
        lines.append(f"  mink there / mink here: {r['mink@peer_over_mink']:.2f}")
        for k, c in result.get("peer_commands", {}).items():
            if k != "versions":
                lines.append(
                    f"  commands {k}: median rel. difference {c['median_rel']:.2g}, max "
                    f"{c['max_rel']:.2g}, {c['within_1e-6']}/{c['compared']} ticks within "
                    f"1e-6 ({c['no_solution']} without a solution)"
                )
    lines += ["", "hqp tick phases (median / p99 us; exclusive of the nested calls)"]
    for n, ph in result["phases"].items():
        cells = [
            f"{p[:12]}={ph[p]['median_us']:.0f}/{ph[p]['p99_us']:.0f}"
            for p in PHASES
            if p in ph and ph[p].get("n")
        ]
        lines.append(f"  {n:<20} " + " ".join(cells))
    lines += _long_and_rtf_lines(result)
    lines += ["", "targets"]
    for k, v in result["targets"].items():
        cand = f" [{v['candidate']}]" if v.get("candidate") else ""
        val = v["value"]
        val_s = f"{val:.3g}" if isinstance(val, float) else str(val)
        verdict = "met" if v["met"] else "NOT met"
        lines.append(f"  {k:<24} {val_s:>8} (target {v['target']}){cand}: {verdict}")
    return "\n".join(lines)


def _long_and_rtf_lines(result: dict[str, Any]) -> list[str]:
    lines = []
    lt = result.get("long_ticks")
    if lt:
        lines += [
            "",
            f"long run: {lt['ticks']} consecutive {lt['candidate']} ticks (gc on): "
            f"{lt['over_1ms']} over 1 ms ({lt['over_1ms_during_gc']} during a gc, "
            f"{lt.get('over_1ms_cpu', 'n/a')} over 1 ms of CPU time), "
            f"{lt['over_500us']} over 500 us, worst {lt['worst_us']:.0f} us, "
            f"median {lt['median_us']:.1f}, p99 {lt['p99_us']:.1f}",
        ]
    rtf = result.get("rtf", {})
    if rtf.get("recording_on"):
        lines += [
            "",
            f"closed loop {Path(rtf['task']).name}, {rtf['seconds']} s at 1 kHz control "
            "and physics: real-time factor (whole run / tick loop only)",
        ]
        for key in ("recording_on", "recording_off", "other_recording_on", "other_recording_off"):
            if key in rtf:
                v = rtf[key]
                solver = rtf.get("other_solver") if key.startswith("other_") else rtf.get("solver")
                lines.append(
                    f"  {key.removeprefix('other_'):<14} {v['rtf']:6.2f} / "
                    f"{v['rtf_loop']:6.2f}   control tick median "
                    f"{v['tick_median_us']:.0f} us  [{solver}]"
                )
    return lines


# ---- the command -----------------------------------------------------------------------
def add_bench_args(p) -> None:
    """Arguments of ``wmm-qp bench`` (argparse)."""
    a = p.add_argument
    a("--ticks", type=int, default=2000, help="warm timed ticks per candidate")
    a("--json", action="store_true", help="print the result as one JSON object")
    a(
        "--long-ticks",
        type=int,
        default=10000,
        help="consecutive hqp ticks to count those over 1 ms (the target asks 100000)",
    )
    a("--long-solver", help="backend of the long run (default: fastest hqp)")
    a(
        "--rtf-seconds",
        type=float,
        default=6.0,
        help="simulated seconds per real-time-factor run (0: skip)",
    )
    a("--rtf-repeats", type=int, default=2, help="runs per recording setting")
    a("--rtf-solver", help="also the real-time factor with the task's controller on this backend")
    a(
        "--replay-s",
        type=float,
        default=1.0,
        help="seconds of recorded closed loop per scenario (the replayed workload)",
    )
    a(
        "--budget-s",
        type=float,
        default=20.0,
        help="timed seconds after which a slow candidate stops",
    )
    a("--seed", type=int, default=0, help="seed of the round orders")
    a("--task", default=str(DEFAULT_TASK), help="task file of the workload and the RTF runs")
    a("--solvers", help="comma-separated backends (default: every installed one)")
    a(
        "--peer-env",
        help="PlaCo's environment (created if missing: python -m venv, pip install placo and"
        " mink): PlaCo and mink timed there, alternating with this process",
    )
    a("--peer-python", default="python3.11", help="the interpreter that creates --peer-env")
    a("--quiet", action="store_true", help="no progress on stderr")


def _check_solvers(names: list[str]) -> None:
    from wmm_qp.control.qp import available_solvers
    from wmm_qp.errors import UnknownChoiceError

    for s in names:
        if s not in available_solvers():
            raise UnknownChoiceError("QP solver", s, available_solvers())


def cmd_bench(args) -> int:
    """``wmm-qp bench``: run, print the table (or JSON)."""
    import json
    import sys

    from wmm_qp.errors import WmmError

    if args.ticks < 1 or args.long_ticks < 0 or args.rtf_repeats < 1:
        raise WmmError("--ticks and --rtf-repeats must be >= 1, --long-ticks >= 0")
    for name, most in (("ticks", 10**6), ("long_ticks", 10**7), ("rtf_repeats", 100)):
        if getattr(args, name) > most:  # bounded before any work: hours at most
            raise WmmError(f"--{name.replace('_', '-')} must be at most {most:,},"
                           f" got {getattr(args, name):,}")  # fmt: skip
    for name, most in (("rtf_seconds", 3600.0), ("replay_s", 600.0), ("budget_s", 3600.0)):
        v = getattr(args, name)
        if not (np.isfinite(v) and 0 <= v <= most) or (name != "rtf_seconds" and v <= 0):
            raise WmmError(f"--{name.replace('_', '-')} must be a positive number of at most"
                           f" {most:g} s, got {v}")  # fmt: skip
    solvers = [s.strip() for s in args.solvers.split(",") if s.strip()] if args.solvers else None
    _check_solvers((solvers or []) + ([args.rtf_solver] if args.rtf_solver else []))

    def progress(msg: str) -> None:
        if not args.quiet:
            print(f"bench: {msg}", file=sys.stderr, flush=True)

    result = run_bench(
        ticks=args.ticks,
        long_ticks_n=args.long_ticks,
        rtf_seconds=args.rtf_seconds,
        rtf_repeats=args.rtf_repeats,
        replay_s=args.replay_s,
        seed=args.seed,
        budget_s=args.budget_s,
        task_path=args.task,
        solvers=solvers,
        long_solver=args.long_solver,
        progress=progress,
        rtf_solver=args.rtf_solver,
        peer_env=args.peer_env,
        peer_python=args.peer_python,
    )
    if args.json:
        print(json.dumps(result, default=_json_default))
    else:
        print(format_table(result))
    return 0


def _json_default(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")
