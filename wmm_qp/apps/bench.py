"""Per-tick latency benchmark (issue 7, DESIGN.md sec. 8): ``wmm-qp bench``.

One run, one machine, one fixed set of configurations, every candidate interleaved:

- ``full_tick``: the control tick without the physics (observer update on a sensor
  reading, admittance, reference eq. 3, controller, plant command) of ``pinv``, ``hqp``
  and ``wqp`` at 1 kHz, ``hqp`` and ``wqp`` on every installed backend and direct path;
- ``phases``: the ``hqp`` tick split into kinematics and Jacobians, observer, FEAE
  gradient, torque-bound linearisation, QP build, solve(s) and the rest. The
  controller exposes no phase timings, so the bench wraps the controller's own methods
  on the instance (``configuration.update``, ``_static_torque``, ``feae_model.evaluate``,
  ``bounds``, ``torque_limit.compute_rows``, ``_levels``, ``_recover``,
  ``backend.solve_hierarchy``): the same calls, in the order the controller makes them;
- ``single_level``: mink's ``solve_ik`` (FrameTask on the end effector + PostureTask
  regularisation, ConfigurationLimit, VelocityLimit; solvers daqp and proxqp) against our
  ``wqp`` on the same single-level problem (no torque bound, no FEAE gradient ascent:
  the level-2 term is the plain ||dq||^2 regularisation), both from q to dq;
- ``rtf``: the closed-loop real-time factor of a task file at 1 kHz control and 1 kHz
  physics, recording on (temporary .rrd) and off;
- ``long_ticks``: N consecutive ``hqp`` full ticks, counting those over 1 ms.

Timing: ``time.perf_counter_ns`` around each tick; candidates run in rounds
(A B C ... A B C ...), each round one pass over the configurations, so that drift
hits all alike; one untimed warm-up round; ``gc.collect()`` before and the garbage
collector off during every timed round (not during ``long_ticks``, which measures the
loop as it runs, collector on, and counts the ticks a collection fell into).
"""

from __future__ import annotations

import gc
import os
import platform
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wmm_qp.paths import PROJECT_DIR, TASKS_DIR

N_BASE = 3  # q = [x_b, y_b, theta_b, q_1..q_7] (wmm_qp.robot)

DEFAULT_TASK = TASKS_DIR / "admittance_feae.toml"
CONTROL_DT_S = 0.001
PHASES = (
    "observer",
    "admittance_reference",
    "kinematics_jacobians",
    "feae_gradient",
    "torque_linearisation",
    "qp_build",
    "solve",
    "rest",
    "total",
)
TARGETS = {
    "hqp_over_mink_median": 1.5,
    "hqp_p99_us": 400.0,
    "wqp_over_mink_median": 0.5,
    "long_ticks_over_1ms": 0,
    "rtf_recording_on": 5.0,
}


# ---- statistics ----------------------------------------------------------------------
def stats_us(samples_ns: np.ndarray | list[int]) -> dict[str, float]:
    """Median, p99, max and mean (us) of tick durations given in ns."""
    a = np.asarray(samples_ns, dtype=float) / 1e3
    if a.size == 0:
        return {
            "n": 0,
            "median_us": float("nan"),
            "p99_us": float("nan"),
            "max_us": float("nan"),
            "mean_us": float("nan"),
        }
    return {
        "n": int(a.size),
        "median_us": float(np.median(a)),
        "p99_us": float(np.percentile(a, 99)),
        "max_us": float(np.max(a)),
        "mean_us": float(np.mean(a)),
    }


# ---- the configuration set -------------------------------------------------------------
@dataclass
class Sample:
    """One benchmark configuration: the state, a reference and a force estimate."""

    q: np.ndarray  # (10)
    dq: np.ndarray  # (10)
    tau_m_nm: np.ndarray  # (7) statics: g(q) - J_m^T f
    x_d_m: np.ndarray  # (3) desired position (1 cm off the current one)
    dx_d_m_s: np.ndarray  # (3) desired velocity
    R_d: np.ndarray  # (3x3) held orientation (a few degrees off the current one)
    f_ext_world_n: np.ndarray  # (3) the force estimate the controller gets


def make_samples(robot, task, n: int, seed: int = 0) -> list[Sample]:
    """``n`` configurations in two runs of n/2, the first near q0, the second near
    q_feae, each run a short random walk as the closed loop would visit it.

    A run starts at its centre plus a random offset (arm joints and base +-0.05, std)
    and moves 0.002 rad (m) per tick along a random direction (2 rad/s at 1 kHz), so
    that warm-started backends see the temporal coherence of a real loop except at the
    two jumps between runs per round. Each run holds its reference as in the closed
    loop: x_d 1 cm off the end effector, 5 cm/s desired velocity, orientation held 2
    degrees off; the force estimate (ON the robot, world, N) changes every 4 ticks,
    taken in turn from zero and the task's force segments."""
    import pinocchio as pin

    rng = np.random.default_rng(seed)
    centres = [
        robot.params.configuration(name)
        for name in ("q0", "q_feae")
        if name in robot.params.configurations
    ]
    forces = [np.zeros(3)] + [np.asarray(s.force_world_n, float) for s in task.forces.segments]
    lo = np.where(np.isfinite(robot.q_lower), robot.q_lower + 0.1, -np.inf)
    hi = np.where(np.isfinite(robot.q_upper), robot.q_upper - 0.1, np.inf)
    out = []
    run_len = max(1, -(-n // len(centres)))
    for k in range(n):
        j = k % run_len
        if j == 0:  # a new run
            start = centres[(k // run_len) % len(centres)] + rng.normal(0.0, 0.05, robot.nq)
            direction = rng.normal(size=robot.nq)
            direction *= 0.002 / np.linalg.norm(direction)
            x_off = rng.normal(0.0, 0.01, 3)
            dx_d = rng.normal(0.0, 0.05, 3)
            rot_off = pin.exp3(rng.normal(0.0, np.deg2rad(2.0), 3))
        q = np.clip(start + j * direction, lo, hi)
        dq = direction / 0.001
        f = forces[(k // 4) % len(forces)]
        J = robot.jacobian(q)
        tau = robot.gravity(q[N_BASE:]) - J[:3, N_BASE:].T @ f
        x, R = robot.fk(q)
        out.append(Sample(q, dq, tau, x + x_off, dx_d.copy(), rot_off @ R, f.copy()))
    return out


# ---- candidates ------------------------------------------------------------------------
class Candidate:
    """Something timed per tick: ``run(k)`` works on sample k; ``block_start`` resets
    what must not drift between rounds (untimed)."""

    def __init__(self, name: str, group: str) -> None:
        self.name, self.group = name, group
        self.samples_ns: list[int] = []
        self.error: str | None = None
        self.truncated = False

    def block_start(self) -> None:
        pass

    def run(self, k: int) -> None:
        raise NotImplementedError

    def extra(self) -> dict[str, Any]:
        return {}


class ClosedLoopTick(Candidate):
    """The control tick of loop.py without the physics: observer.update(reading),
    deadband, admittance, reference, controller.step, plant.command.

    The controller gets the sample's force estimate (deadbanded), not the observer's
    output, so that every candidate solves the same problems; the observer still runs
    on the sample's reading (its cost does not depend on its state)."""

    def __init__(self, name, group, task, robot, samples, controller_cfg, feae_cfg):
        super().__init__(name, group)
        from wmm_qp.control.admittance import AdmittanceFilter
        from wmm_qp.control.controllers import make_controller
        from wmm_qp.control.reference import EndEffectorReference
        from wmm_qp.estimation import deadband, make_observer
        from wmm_qp.robot.friction import FrictionParams
        from wmm_qp.robot.interface import SensorReading
        from wmm_qp.sim import make_plant

        dt = task.control_dt_s
        self.samples = samples
        self.controller = make_controller(controller_cfg, feae_cfg, robot, dt)
        friction = FrictionParams.from_config(task.plant) if task.plant.friction else None
        self.observer = make_observer(task.observer, robot, dt, friction)
        self.admittance = AdmittanceFilter(task.admittance, dt)
        self.reference = EndEffectorReference(robot, controller_cfg.K_x, controller_cfg.K_rot)
        self.plant = make_plant(task, robot=robot)
        self.f_adm = [deadband(s.f_ext_world_n, task.observer.deadband_n) for s in samples]
        self._reading = SensorReading
        self._t = 0.0
        self._dt = dt
        self.statuses: dict[str, int] = {}

    def block_start(self) -> None:
        self.admittance.reset()  # keeps x_d from drifting away round after round

    def run(self, k: int) -> None:
        s = self.samples[k]
        self._t += self._dt
        self.observer.update(self._reading(self._t, s.q, s.dq, s.tau_m_nm))
        f = self.f_adm[k]
        x_e, dx_e = self.admittance.step(f)
        self.reference.R_d = s.R_d
        dx_r = self.reference.twist(s.q, s.x_d_m + x_e, s.dx_d_m_s + dx_e)
        out = self.controller.step(s.q, dx_r, f)
        self.plant.command(out.u)
        self.statuses[out.status] = self.statuses.get(out.status, 0) + 1

    def extra(self) -> dict[str, Any]:
        return {"statuses": dict(self.statuses)}


class SingleLevelWqp(Candidate):
    """Our wqp on mink's single-level problem: reference (eq. 3) + controller.step with
    no torque bound and FEAE off (level 2 is ||dq||^2), no force."""

    def __init__(self, name, group, robot, samples, controller_cfg, feae_cfg, dt):
        super().__init__(name, group)
        from wmm_qp.control.controllers import make_controller
        from wmm_qp.control.reference import EndEffectorReference

        self.samples = samples
        self.controller = make_controller(controller_cfg, feae_cfg, robot, dt)
        self.reference = EndEffectorReference(robot, controller_cfg.K_x, controller_cfg.K_rot)
        self.f0 = np.zeros(3)
        self.statuses: dict[str, int] = {}

    def run(self, k: int) -> None:
        s = self.samples[k]
        self.reference.R_d = s.R_d
        dx_r = self.reference.twist(s.q, s.x_d_m)
        out = self.controller.step(s.q, dx_r, self.f0)
        self.statuses[out.status] = self.statuses.get(out.status, 0) + 1

    def extra(self) -> dict[str, Any]:
        return {"statuses": dict(self.statuses)}


class MinkSolveIk(Candidate):
    """mink's own tick: Configuration.update(q), the FrameTask target, the PostureTask
    target (= q: pure ||v||^2 regularisation), ``mink.solve_ik``.

    Equivalent to ``SingleLevelWqp``: FrameTask gain K_x dt makes J v = K_x (x_d - x)
    (mink's Delta q = v dt); costs 1 (frame) and 1/sqrt(w) (posture) give the weights
    w : 1 of wqp; ConfigurationLimit(gain = joint_limit_gain, margin =
    joint_limit_margin_rad); VelocityLimit on the seven arm joints at dq_max. mink has no
    wheel-speed rows (ours has 8 more inequality rows)."""

    def __init__(self, name, group, robot, samples, solver, controller_cfg, dt):
        super().__init__(name, group)
        import mink

        self.mink = mink
        self.samples = samples
        self.solver = solver
        self.dt = dt
        model = robot.mj_model
        self.configuration = mink.Configuration(model, robot.q0.copy())
        self.frame_task = mink.FrameTask(
            robot.params.ee_frame,
            "body",
            position_cost=1.0,
            orientation_cost=1.0,
            gain=min(1.0, controller_cfg.K_x * dt),
        )
        w = controller_cfg.wqp_task_weight
        self.posture_task = mink.PostureTask(model, cost=1.0 / np.sqrt(w))
        vmax = dict(zip(robot.params.arm_joints, robot.params.dq_max_rad_s, strict=True))
        self.limits = [
            mink.ConfigurationLimit(
                model,
                gain=controller_cfg.joint_limit_gain,
                min_distance_from_limits=controller_cfg.joint_limit_margin_rad,
            ),
            mink.VelocityLimit(model, {k: float(v) for k, v in vmax.items()}),
        ]
        self.targets = [
            mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(s.R_d), s.x_d_m)
            for s in samples
        ]
        self.failures = 0

    def run(self, k: int) -> None:
        s = self.samples[k]
        self.configuration.update(s.q)
        self.frame_task.set_target(self.targets[k])
        self.posture_task.set_target(s.q)
        try:
            self.mink.solve_ik(
                self.configuration,
                [self.frame_task, self.posture_task],
                self.dt,
                self.solver,
                limits=self.limits,
            )
        except self.mink.NoSolutionFound:
            self.failures += 1

    def extra(self) -> dict[str, Any]:
        return {"failures": self.failures}


class _Probe:
    """Accumulates the wall time of wrapped calls during one tick (ns)."""

    def __init__(self) -> None:
        self.t: dict[str, int] = {}

    def wrap(self, obj: Any, attr: str, key: str) -> bool:
        fn = getattr(obj, attr, None)
        if fn is None:
            return False
        t, clock = self.t, time.perf_counter_ns

        def timed(*args, **kwargs):
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                t[key] = t.get(key, 0) + clock() - t0

        setattr(obj, attr, timed)  # on the instance: the class is untouched
        return True


class ProbedHqpTick(ClosedLoopTick):
    """``ClosedLoopTick`` with the hqp controller's own calls wrapped to time its phases."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.install_probe()

    def install_probe(self) -> None:
        """Wrap the controller's phase calls (again, after its parts were swapped)."""
        self.probe = _Probe()
        c = self.controller
        p = self.probe
        self.wrapped = {
            "update": p.wrap(c.configuration, "update", "update"),
            "static_torque": p.wrap(c.configuration, "_static_torque", "static_torque"),
            "feae": p.wrap(c.configuration.feae_model, "evaluate", "feae")
            if getattr(c.configuration, "feae_model", None) is not None
            else False,
            "bounds": p.wrap(c, "bounds", "bounds"),
            "torque_rows": p.wrap(c.torque_limit, "compute_rows", "torque_rows")
            if getattr(c, "torque_limit", None) is not None
            else False,
            "levels": p.wrap(c, "_levels", "levels"),
            "recover": p.wrap(c, "_recover", "recover"),
            "solve": p.wrap(c.backend, "solve_hierarchy", "solve"),
        }
        self.phase_ns: dict[str, list[int]] = {name: [] for name in PHASES}

    def run(self, k: int) -> None:
        s = self.samples[k]
        t = self.probe.t
        t.clear()
        clock = time.perf_counter_ns
        t0 = clock()
        self._t += self._dt
        self.observer.update(self._reading(self._t, s.q, s.dq, s.tau_m_nm))
        t1 = clock()
        f = self.f_adm[k]
        x_e, dx_e = self.admittance.step(f)
        self.reference.R_d = s.R_d
        dx_r = self.reference.twist(s.q, s.x_d_m + x_e, s.dx_d_m_s + dx_e)
        t2 = clock()
        out = self.controller.step(s.q, dx_r, f)
        self.plant.command(out.u)
        t3 = clock()
        self.statuses[out.status] = self.statuses.get(out.status, 0) + 1
        g = t.get
        torque = g("static_torque", 0) + g("torque_rows", 0)
        solve = g("solve", 0) + g("recover", 0)
        ph = self.phase_ns
        ph["observer"].append(t1 - t0)
        ph["admittance_reference"].append(t2 - t1)
        ph["kinematics_jacobians"].append(g("update", 0) - g("static_torque", 0) - g("feae", 0))
        ph["feae_gradient"].append(g("feae", 0))
        ph["torque_linearisation"].append(torque)
        ph["qp_build"].append(g("bounds", 0) - g("torque_rows", 0) + g("levels", 0) - g("solve", 0))
        ph["solve"].append(solve)
        ph["rest"].append(
            (t3 - t2) - g("update", 0) - g("bounds", 0) - g("levels", 0) - g("recover", 0)
        )
        ph["total"].append(t3 - t0)

    def extra(self) -> dict[str, Any]:
        return {
            "statuses": dict(self.statuses),
            "wrapped": self.wrapped,
            "phases": {name: stats_us(v) for name, v in self.phase_ns.items()},
        }


# ---- the timing loop -------------------------------------------------------------------
def time_rounds(
    candidates: list[Candidate],
    n_samples: int,
    n_ticks: int,
    progress: Callable[[str], None] | None = None,
    budget_s: float = 20.0,
) -> None:
    """Run every candidate over all samples per round, A B C ... A B C, until each has
    ``n_ticks`` timed ticks; one untimed warm-up round first. A candidate that raises
    is dropped (its error kept); one whose timed ticks add up to more than
    ``budget_s`` stops early (``truncated``: its statistics have fewer ticks)."""
    clock = time.perf_counter_ns
    budget_ns = budget_s * 1e9
    n_rounds = max(1, -(-n_ticks // n_samples))
    for r in range(n_rounds + 1):
        timed = r > 0
        if progress is not None and (r % 20 == 0 or r == n_rounds):
            progress(f"round {r}/{n_rounds}")
        for c in candidates:
            if c.error is not None or c.truncated:
                continue
            c.block_start()
            gc.collect()
            gc.disable()
            try:
                buf = c.samples_ns
                for k in range(n_samples):
                    t0 = clock()
                    c.run(k)
                    dt = clock() - t0
                    if timed:
                        buf.append(dt)
            except Exception as exc:  # a benchmark reports a broken candidate, no crash
                c.error = f"{type(exc).__name__}: {exc}"
            finally:
                gc.enable()
            if timed and sum(c.samples_ns) > budget_ns:
                c.truncated = True
        if r == 0:  # forget the warm-up's side effects on the counters
            for c in candidates:
                for attr in ("statuses", "phase_ns"):
                    d = getattr(c, attr, None)
                    if isinstance(d, dict):
                        for key in d:
                            d[key] = [] if attr == "phase_ns" else 0
                if hasattr(c, "failures"):
                    c.failures = 0


def long_ticks(candidate: Candidate, n_samples: int, n_ticks: int) -> dict[str, Any]:
    """``n_ticks`` consecutive ticks, garbage collector on (as in the loop); the count
    over 1 ms, the worst, and how many of the slow ones a collection fell into."""
    clock = time.perf_counter_ns
    gc_ns: list[tuple[int, int]] = []
    starts: dict[int, int] = {}

    def on_gc(phase: str, info: dict) -> None:
        if phase == "start":
            starts[info["generation"]] = clock()
        else:
            gc_ns.append((starts.pop(info["generation"], clock()), clock()))

    times = np.zeros(n_ticks, dtype=np.int64)
    ends = np.zeros(n_ticks, dtype=np.int64)
    gc.collect()
    gc.callbacks.append(on_gc)
    try:
        for i in range(n_ticks):
            if i % n_samples == 0:
                candidate.block_start()
            t0 = clock()
            candidate.run(i % n_samples)
            t1 = clock()
            times[i], ends[i] = t1 - t0, t1
    finally:
        gc.callbacks.remove(on_gc)
    slow = np.flatnonzero(times > 1_000_000)
    with_gc = 0
    for i in slow:
        t1, t0 = ends[i], ends[i] - times[i]
        if any(a < t1 and b > t0 for a, b in gc_ns):
            with_gc += 1
    out = stats_us(times)
    out.update(
        {
            "solver": candidate.name.split("/", 1)[-1],
            "ticks": int(n_ticks),
            "over_1ms": int(slow.size),
            "over_1ms_during_gc": int(with_gc),
            "over_500us": int(np.count_nonzero(times > 500_000)),
            "worst_us": float(times.max() / 1e3) if n_ticks else float("nan"),
            "gc_collections": len(gc_ns),
        }
    )
    return out


def real_time_factor(task, seconds: float, recording: bool, robot) -> dict:
    """Run ``task`` at 1 kHz control and 1 kHz physics for ``seconds`` of simulated
    time; RTF = simulated / wall time, of the tick loop alone (first to last tick) and
    of the whole ``run_task`` call (set-up, recording close and metrics included)."""
    from wmm_qp.runtime.run import run_task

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
    loop_sim = (n - 1) * CONTROL_DT_S
    tick_us = np.asarray(res.log.data["tick_time_us"][:n], dtype=float)
    return {
        "recording": recording,
        "sim_s": n * CONTROL_DT_S,
        "ticks": int(n),
        "wall_s": wall,
        "rtf": (n * CONTROL_DT_S) / wall if wall > 0 else float("nan"),
        "rtf_loop": loop_sim / loop_wall if loop_wall > 0 else float("nan"),
        "tick_median_us": float(np.median(tick_us)) if n else float("nan"),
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

    root = PROJECT_DIR
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "wmm_qp"],
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.split("\n")
    except (OSError, subprocess.SubprocessError):
        return {}
    return {"commit": head, "uncommitted": [d[3:] for d in dirty if d.strip()]}


def _blas() -> list[dict[str, Any]]:
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return []
    return [
        {k: i.get(k) for k in ("internal_api", "version", "architecture", "num_threads")}
        for i in threadpool_info()
    ]


def run_bench(
    ticks: int = 2000,
    long_ticks_n: int = 10000,
    rtf_seconds: float = 6.0,
    rtf_repeats: int = 2,
    n_samples: int = 32,
    budget_s: float = 20.0,
    seed: int = 0,
    task_path: str | Path = DEFAULT_TASK,
    solvers: list[str] | None = None,
    long_solver: str | None = None,
    progress: Callable[[str], None] | None = None,
    rtf_solver: str | None = None,
) -> dict[str, Any]:
    """The whole benchmark; returns the JSON-ready result (times in us). ``rtf_solver``:
    the real-time factor also with the task's controller on this backend (the runs
    alternate with the task's own)."""
    from wmm_qp.control.feae import FeaeConfig
    from wmm_qp.control.qp import available_solvers
    from wmm_qp.robot import RobotModel
    from wmm_qp.task import load_task

    say = progress or (lambda msg: None)
    task_file = load_task(task_path)  # read once: the file may change during a long run
    task = task_file.with_overrides(control_dt_s=CONTROL_DT_S, plant={"physics_dt_s": CONTROL_DT_S})
    robot = RobotModel(task.robot_file)
    samples = make_samples(robot, task, n_samples, seed)
    installed = available_solvers()
    names = installed if solvers is None else [s for s in solvers if s in installed]
    base_cfg = task.controller
    dt = task.control_dt_s
    repl = __import__("dataclasses").replace

    full: list[Candidate] = [
        ClosedLoopTick(
            "pinv", "full_tick", task, robot, samples, repl(base_cfg, kind="pinv"), task.feae
        )
    ]
    for kind in ("hqp", "wqp"):
        for s in names:
            cfg = repl(base_cfg, kind=kind, solver=s)
            full.append(
                ClosedLoopTick(f"{kind}/{s}", "full_tick", task, robot, samples, cfg, task.feae)
            )
    probed = [
        ProbedHqpTick(
            f"hqp/{s}",
            "phases",
            task,
            robot,
            samples,
            repl(base_cfg, kind="hqp", solver=s),
            task.feae,
        )
        for s in names
    ]
    single_cfg = repl(base_cfg, kind="wqp", torque_bound=False)
    feae_off = FeaeConfig(enabled=False)
    single: list[Candidate] = [
        MinkSolveIk(f"mink/{s}", "single_level", robot, samples, s, single_cfg, dt)
        for s in ("daqp", "proxqp")
    ]
    single += [
        SingleLevelWqp(
            f"wqp/{s}", "single_level", robot, samples, repl(single_cfg, solver=s), feae_off, dt
        )
        for s in names
    ]
    candidates = full + probed + single
    say(f"{len(candidates)} candidates x {ticks} ticks on {n_samples} configurations")
    t_start = time.perf_counter()
    time_rounds(candidates, n_samples, ticks, progress=say, budget_s=budget_s)
    timed_s = time.perf_counter() - t_start

    def section(group: str) -> dict[str, Any]:
        out = {}
        for c in candidates:
            if c.group == group:
                entry = stats_us(c.samples_ns)
                entry.update(c.extra())
                if c.error:
                    entry["error"] = c.error
                if c.truncated:
                    entry["truncated"] = True
                out[c.name] = entry
        return out

    result: dict[str, Any] = {
        "meta": {
            "command_ticks": ticks,
            "samples": n_samples,
            "seed": seed,
            "task": str(task_path),
            "control_dt_s": CONTROL_DT_S,
            "solvers": names,
            "timed_rounds_s": timed_s,
            "machine": platform.machine(),
            "cpus": os.cpu_count(),
            "loadavg_start": list(os.getloadavg()),
            "openblas_env": {
                k: os.environ.get(k) for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")
            },
            "blas": _blas(),
            "git": _git(),
            "versions": _versions(),
            "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        },
        "full_tick": section("full_tick"),
        "phases": {
            name: e.pop("phases", {}) | {"_statuses": e.get("statuses", {})}
            for name, e in section("phases").items()
        },
        "single_level": section("single_level"),
    }

    # long ticks on the fastest hqp backend (or the one asked for)
    hqp = {n: e for n, e in result["full_tick"].items() if n.startswith("hqp/") and e["n"]}
    if long_solver is None and hqp:
        long_solver = min(hqp, key=lambda n: hqp[n]["median_us"]).split("/", 1)[1]
    if long_ticks_n > 0 and long_solver is not None:
        say(f"{long_ticks_n} consecutive hqp/{long_solver} ticks")
        cand = ClosedLoopTick(
            f"hqp/{long_solver}",
            "long",
            task,
            robot,
            samples,
            repl(base_cfg, kind="hqp", solver=long_solver),
            task.feae,
        )
        for k in range(n_samples):  # warm-up
            cand.run(k)
        result["long_ticks"] = long_ticks(cand, n_samples, long_ticks_n)
    else:
        result["long_ticks"] = None

    # closed-loop real-time factor, recording on and off alternately
    rtf: dict[str, Any] = {"task": str(task_path), "seconds": rtf_seconds, "runs": []}
    rtf["solver"] = task_file.controller.solver
    variants = [(None, task_file)]
    if rtf_solver is not None:
        variants.append((rtf_solver, task_file.with_overrides(controller={"solver": rtf_solver})))
        rtf["other_solver"] = rtf_solver
    if rtf_seconds > 0:
        try:
            for rep in range(rtf_repeats):
                for recording in (True, False):
                    on = "on" if recording else "off"
                    for solver, t in variants:
                        which = solver or "task solver"
                        say(f"RTF {rtf_seconds} s, recording {on}, {which} ({rep + 1})")
                        run = real_time_factor(t, rtf_seconds, recording, robot)
                        run["solver"] = t.controller.solver
                        run["other"] = solver is not None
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
            if not runs:
                continue
            rtf[key] = {
                "rtf": float(np.median([r["rtf"] for r in runs])),
                "rtf_loop": float(np.median([r["rtf_loop"] for r in runs])),
                "tick_median_us": float(np.median([r["tick_median_us"] for r in runs])),
            }
    result["rtf"] = rtf
    result["meta"]["loadavg_end"] = list(os.getloadavg())
    result["ratios"] = ratios(result)
    result["targets"] = targets(result)
    return result


def _median(section: dict, name: str) -> float:
    e = section.get(name)
    return float(e["median_us"]) if e and e.get("n") else float("nan")


def ratios(result: dict[str, Any]) -> dict[str, Any]:
    """Median ratios: each full tick / pinv; each hqp full tick / mink's best; each
    single-level wqp / mink's best (mink's best: the faster of its daqp and proxqp)."""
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
        "wqp_over_mink": {},
    }
    for n in full:
        out["over_pinv"][n] = _median(full, n) / pinv
        if n.startswith("hqp/"):
            out["hqp_over_mink"][n] = _median(full, n) / best
    for n in single:
        if n.startswith("wqp/"):
            out["wqp_over_mink"][n] = _median(single, n) / best
    return out


def targets(result: dict[str, Any]) -> dict[str, Any]:
    """Issue 7's targets against this run, on the best backend for each."""
    r = result["ratios"]

    def best(d: dict) -> tuple[str | None, float]:
        d = {k: v for k, v in d.items() if np.isfinite(v)}
        if not d:
            return None, float("nan")
        k = min(d, key=d.get)
        return k, d[k]

    out: dict[str, Any] = {}
    name, v = best(r["hqp_over_mink"])
    out["hqp_over_mink_median"] = {
        "target": TARGETS["hqp_over_mink_median"],
        "value": v,
        "candidate": name,
        "met": bool(v <= 1.5),
    }
    hqp = {
        n: e["p99_us"] for n, e in result["full_tick"].items() if n.startswith("hqp/") and e["n"]
    }
    name, v = best(hqp)
    out["hqp_p99_us"] = {
        "target": TARGETS["hqp_p99_us"],
        "value": v,
        "candidate": name,
        "met": bool(v <= 400.0),
    }
    name, v = best(r["wqp_over_mink"])
    out["wqp_over_mink_median"] = {
        "target": TARGETS["wqp_over_mink_median"],
        "value": v,
        "candidate": name,
        "met": bool(v <= 0.5),
    }
    lt = result.get("long_ticks")
    if lt:
        out["long_ticks_over_1ms"] = {
            "target": 0,
            "value": lt["over_1ms"],
            "ticks": lt["ticks"],
            "candidate": f"hqp/{lt['solver']}",
            "met": lt["over_1ms"] == 0 and lt["ticks"] >= 100000,
        }
    on = result["rtf"].get("recording_on")
    if on:
        out["rtf_recording_on"] = {
            "target": TARGETS["rtf_recording_on"],
            "value": on["rtf"],
            "met": bool(on["rtf"] >= 5.0),
        }
    return out


# ---- the table -------------------------------------------------------------------------
def format_table(result: dict[str, Any]) -> str:
    """The human-readable tables (us)."""
    lines: list[str] = []
    r = result["ratios"]
    mink_ref = r.get("mink_reference")

    def row(name: str, e: dict, ratio: str = "", note: str = "") -> str:
        if e.get("error"):
            return f"  {name:<24} error: {e['error']}"
        if e.get("truncated"):
            note = f"(stopped after {e['n']} ticks: time budget) " + note
        return (
            f"  {name:<24} {e['median_us']:9.1f} {e['p99_us']:9.1f} {e['max_us']:9.1f}"
            f"  {ratio:<24} {note}"
        )

    def statuses(e: dict) -> str:
        st = {k: v for k, v in e.get("statuses", {}).items() if k != "ok" and v}
        return " ".join(f"{k}={v}" for k, v in sorted(st.items()))

    head = f"  {'candidate':<24} {'median':>9} {'p99':>9} {'max':>9}  ratios (median)"
    m = result["meta"]
    lines.append(
        f"wmm-qp bench: {m['samples']} configurations, {m['command_ticks']} ticks per "
        f"candidate, 1 kHz, times in us"
    )
    lines.append("")
    lines.append("full tick (observer, admittance, reference, controller, command)")
    lines.append(head)
    for n, e in result["full_tick"].items():
        parts = [f"/pinv {r['over_pinv'].get(n, float('nan')):.2f}"]
        if n in r["hqp_over_mink"]:
            parts.append(f"/mink {r['hqp_over_mink'][n]:.2f}")
        lines.append(row(n, e, "  ".join(parts), statuses(e)))
    lines.append("")
    lines.append(f"single-level problem (mink's, from q to dq); ratio to {mink_ref}")
    lines.append(head)
    for n, e in result["single_level"].items():
        ratio = f"/mink {r['wqp_over_mink'][n]:.2f}" if n in r["wqp_over_mink"] else ""
        note = statuses(e) or (f"failures={e['failures']}" if e.get("failures") else "")
        lines.append(row(n, e, ratio, note))
    lines.append("")
    lines.append("hqp tick phases (median / p99 us; controller methods wrapped on the instance)")
    for n, ph in result["phases"].items():
        cells = [
            f"{p[:12]}={ph[p]['median_us']:.0f}/{ph[p]['p99_us']:.0f}"
            for p in PHASES
            if p in ph and ph[p].get("n")
        ]
        lines.append(f"  {n:<20} " + " ".join(cells))
    lt = result.get("long_ticks")
    if lt:
        lines.append("")
        lines.append(
            f"long run: {lt['ticks']} consecutive hqp/{lt['solver']} ticks (gc on): "
            f"{lt['over_1ms']} over 1 ms ({lt['over_1ms_during_gc']} during a gc), "
            f"{lt['over_500us']} over 500 us, worst {lt['worst_us']:.0f} us, "
            f"median {lt['median_us']:.1f}, p99 {lt['p99_us']:.1f}"
        )
    rtf = result.get("rtf", {})
    if rtf.get("recording_on"):
        lines.append("")
        lines.append(
            f"closed loop {Path(rtf['task']).name}, {rtf['seconds']} s at 1 kHz control "
            "and physics: real-time factor (whole run / tick loop only)"
        )
        for key in ("recording_on", "recording_off", "other_recording_on", "other_recording_off"):
            if key not in rtf:
                continue
            v = rtf[key]
            other = key.startswith("other_")
            solver = rtf.get("other_solver") if other else rtf.get("solver", "task's solver")
            lines.append(
                f"  {key.removeprefix('other_'):<14} {v['rtf']:6.2f} / {v['rtf_loop']:6.2f}   "
                f"control tick median {v['tick_median_us']:.0f} us  [{solver}]"
            )
    lines.append("")
    lines.append("targets (issue 7)")
    for k, v in result["targets"].items():
        cand = f" [{v['candidate']}]" if v.get("candidate") else ""
        val = v["value"]
        val_s = f"{val:.3g}" if isinstance(val, float) else str(val)
        lines.append(
            f"  {k:<22} {val_s:>8} (target {v['target']}){cand}: {'met' if v['met'] else 'NOT met'}"
        )
    return "\n".join(lines)


# ---- the command -----------------------------------------------------------------------
def add_bench_args(p) -> None:
    """Arguments of ``wmm-qp bench`` (argparse)."""
    p.add_argument("--ticks", type=int, default=2000, help="timed ticks per candidate")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument(
        "--long-ticks",
        type=int,
        default=10000,
        help="consecutive hqp ticks to count those over 1 ms (issue 7: 100000)",
    )
    p.add_argument("--long-solver", help="backend of the long run (default: fastest hqp)")
    p.add_argument(
        "--rtf-seconds",
        type=float,
        default=6.0,
        help="simulated seconds per real-time-factor run (0: skip)",
    )
    p.add_argument("--rtf-repeats", type=int, default=2, help="runs per recording setting")
    p.add_argument(
        "--rtf-solver",
        help="also the real-time factor with the task's controller on this backend",
    )
    p.add_argument("--configs", type=int, default=32, help="number of configurations")
    p.add_argument(
        "--budget-s",
        type=float,
        default=20.0,
        help="timed seconds after which a slow candidate stops",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the configurations")
    p.add_argument("--task", default=str(DEFAULT_TASK), help="task file of the RTF runs")
    p.add_argument("--solvers", help="comma-separated backends (default: every installed one)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def cmd_bench(args) -> int:
    """``wmm-qp bench``: run, print the table (or JSON)."""
    import json
    import sys

    from wmm_qp.errors import WmmError

    if args.ticks < 1 or args.configs < 1 or args.long_ticks < 0 or args.rtf_repeats < 1:
        raise WmmError("--ticks, --configs and --rtf-repeats must be >= 1, --long-ticks >= 0")
    if not (np.isfinite(args.rtf_seconds) and args.rtf_seconds >= 0):
        raise WmmError(f"--rtf-seconds must be >= 0, got {args.rtf_seconds}")
    solvers = None
    rtf_solver = getattr(args, "rtf_solver", None)
    if rtf_solver is not None:
        from wmm_qp.control.qp import available_solvers
        from wmm_qp.errors import UnknownChoiceError

        if rtf_solver not in available_solvers():
            raise UnknownChoiceError("QP solver", rtf_solver, available_solvers())
    if args.solvers:
        from wmm_qp.control.qp import available_solvers
        from wmm_qp.errors import UnknownChoiceError

        solvers = [s.strip() for s in args.solvers.split(",") if s.strip()]
        for s in solvers:
            if s not in available_solvers():
                raise UnknownChoiceError("QP solver", s, available_solvers())

    def progress(msg: str) -> None:
        if not args.quiet:
            print(f"bench: {msg}", file=sys.stderr, flush=True)

    result = run_bench(
        ticks=args.ticks,
        long_ticks_n=args.long_ticks,
        rtf_seconds=args.rtf_seconds,
        rtf_repeats=args.rtf_repeats,
        n_samples=args.configs,
        seed=args.seed,
        budget_s=args.budget_s,
        task_path=args.task,
        solvers=solvers,
        long_solver=args.long_solver,
        progress=progress,
        rtf_solver=rtf_solver,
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
