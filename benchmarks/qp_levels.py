"""How the hqp levels fare per backend: fallbacks on random feasible samples, the statuses
along a smooth loaded trajectory, and the worst QP solve time in the shipped tasks.

    python benchmarks/qp_levels.py samples [--n 500] [--seed 0] [--solvers a,b]
    python benchmarks/qp_levels.py trajectory [--ticks 3100] [--solvers a,b]
    python benchmarks/qp_levels.py tasks [--solvers default] [--tasks a.toml,b.toml]

``samples``: joints uniform within their limits, a force of 0..40 N in a random direction,
a twist of up to 0.1 m/s and 0.1 rad/s per axis, each tick from rest on the hqp of
tasks/admittance_feae.toml (FEAE on, arm velocity weight 100). A fallback is a tick whose
QP failed (dq = 0 is inside every bound there, so a feasible point always exists). Each
backend's optimum is compared with clarabel's: the primary residual ||J dq - dx_r|| and
the second level's objective at the command.

``trajectory``: q from q0 to q_feae along a smoothstep over the ticks, the downward load
ramping from 0 to 31 N with it, stepped as a closed loop would (the previous command
kept); the status counts.

``tasks``: every shipped task run headless with its own solver (or ``--solvers``), the
QP calls of each tick timed (recovery level and hierarchy); the worst and the 99th
percentile per task.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OPTIONS = {"stack": {"feae": {"arm_velocity_weight": 100.0}}}
FEAE = {"enabled": True, "k_N": 5.0}


def _draws(n: int, seed: int, robot) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    from wmm_qp.testing import random_configuration

    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = random_configuration(robot, rng)
        direction = rng.normal(size=3)
        f = rng.uniform(0.0, 40.0) * direction / np.linalg.norm(direction)
        twist = rng.uniform(-0.1, 0.1, size=6)
        out.append((q, twist, f))
    return out


def _level_values(ctrl, dq: np.ndarray) -> tuple[float, float]:
    """(the primary residual, the second level's objective) at dq for ctrl's last state."""
    levels, (A1, b1) = ctrl.stack.level_rows(ctrl.configuration)
    r1 = float(np.linalg.norm(A1 @ dq - b1))
    second = [lv for lv in levels if lv.index == 1]
    r2 = float(np.sum((second[0].A @ dq - second[0].b) ** 2)) if second else 0.0
    return r1, r2


def samples(n: int, seed: int, solvers: list[str]) -> None:
    from wmm_qp.robot import RobotModel
    from wmm_qp.testing import command_at, make

    robot = RobotModel()
    draws = _draws(n, seed, robot)
    ctrls = {s: make("hqp", robot=robot, solver=s, feae=FEAE, **OPTIONS) for s in solvers}
    ref = make("hqp", robot=robot, solver="clarabel", feae=FEAE, **OPTIONS)
    print(f"{n} samples, seed {seed}; optimum against clarabel (sequential levels)")
    print(f"{'backend':>16} {'fallbacks':>9} {'stuck':>6} {'sec_failed':>10} "
          f"{'max dr1':>9} {'max dr2 rel':>11} {'max |ddq|':>9} {'worst ms':>8}")  # fmt: skip
    refs = []
    for q, twist, f in draws:
        out = command_at(ref, q, twist, f)
        refs.append((out, _level_values(ref, out.dq)))
    for name, ctrl in ctrls.items():
        counts: Counter = Counter()
        dr1 = dr2 = ddq = worst = 0.0
        for (q, twist, f), (rout, (r1_ref, r2_ref)) in zip(draws, refs, strict=True):
            t0 = time.perf_counter()
            out = command_at(ctrl, q, twist, f)
            worst = max(worst, time.perf_counter() - t0)
            counts[out.status] += 1
            counts["failed"] += out.qp_failed
            if out.qp_failed or rout.qp_failed:
                continue
            r1, r2 = _level_values(ctrl, out.dq)
            dr1 = max(dr1, r1 - r1_ref)
            if abs(r1 - r1_ref) < 1e-6:
                dr2 = max(dr2, (r2 - r2_ref) / max(1.0, r2_ref))
            ddq = max(ddq, float(np.abs(out.dq - rout.dq).max()))
        print(f"{name:>16} {counts['failed']:>9} {counts['primary_stuck']:>6} "
              f"{counts['secondary_failed']:>10} {dr1:>9.1e} {dr2:>11.1e} {ddq:>9.1e} "
              f"{1e3 * worst:>8.2f}")  # fmt: skip


def trajectory(
    ticks: int, solvers: list[str], follow: bool, options: dict, ramp: float = 1.0
) -> None:
    from wmm_qp.robot import RobotModel
    from wmm_qp.testing import make

    robot = RobotModel()
    q_a, q_b = robot.q0, robot.params.configuration("q_feae")

    def q_at(k: int) -> np.ndarray:
        s = min(k, ticks - 1) / (ticks - 1)
        return q_a + s * s * (3.0 - 2.0 * s) * (q_b - q_a)

    print(f"q0 -> q_feae in {ticks} ticks, downward load ramping 0 -> 31 N over the first"
          f" {100 * ramp:g}%; twist: "
          f"{'the trajectory' if follow else 'zero'}; options {options}")  # fmt: skip
    for name in solvers:
        ctrl = make("hqp", robot=robot, solver=name, feae=FEAE, **options)
        ctrl.reset()
        counts: Counter = Counter()
        worst = 0.0
        for k in range(ticks):
            q = q_at(k)
            s = min(1.0, k / (ramp * (ticks - 1)))
            twist = robot.jacobian(q) @ (q_at(k + 1) - q) / ctrl.dt_s if follow else np.zeros(6)
            t0 = time.perf_counter()
            out = ctrl.step(q, twist, np.array([0.0, 0.0, -31.0 * s * s * (3.0 - 2.0 * s)]))
            if k:  # the first tick compiles
                worst = max(worst, time.perf_counter() - t0)
            counts[out.status] += 1
        share = ", ".join(f"{k} {v} ({100 * v / ticks:.1f}%)" for k, v in sorted(counts.items()))
        print(f"{name:>16}: {share}; worst tick {1e3 * worst:.2f} ms")


class _Timed:
    """A backend whose QP calls are timed (delegates everything): each call is made
    ``repeat`` times and its fastest time kept (on a loaded machine the minimum is what
    the solve costs; the rest is other processes' time)."""

    def __init__(self, inner, repeat: int = 1) -> None:
        self.inner, self.times, self.repeat = inner, [], repeat

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def _timed(self, call, *args):
        best = math.inf
        for _ in range(self.repeat):
            t0 = time.perf_counter()
            try:
                out = call(*args)
            finally:
                best = min(best, time.perf_counter() - t0)
        self.times.append(best)
        return out

    def solve(self, problem, slot=""):
        return self._timed(self.inner.solve, problem, slot)

    def solve_hierarchy(self, levels, hard, regularisation):
        return self._timed(self.inner.solve_hierarchy, levels, hard, regularisation)


def tasks(paths: list[Path], solvers: list[str], repeat: int = 1) -> None:
    import wmm_qp.control.qp as qp
    from wmm_qp.control.qp import QpBackend
    from wmm_qp.runtime import run_task
    from wmm_qp.task import load_task

    made: list[_Timed] = []
    original = qp.make_backend

    def timed(name: str) -> QpBackend:
        backend = _Timed(original(name), repeat)
        made.append(backend)
        return backend

    qp.make_backend = timed  # build_parts imports it from the package at call time
    print(f"{'task':>26} {'solver':>14} {'QP calls':>8} {'p99 ms':>7} {'worst ms':>8} "
          f"{'fallback':>8} {'stuck':>6}")  # fmt: skip
    for path in paths:
        task = load_task(path)
        if task.mode == "hold" or task.controller.kind == "pinv":
            continue
        for solver in solvers:
            run = task if solver == "own" else task.with_overrides(controller={"solver": solver})
            made.clear()
            metrics = run_task(run).metrics
            times = np.array([t for b in made for t in b.times]) * 1e3
            if not times.size:
                continue
            p99 = float(np.percentile(times, 99))
            print(f"{path.stem:>26} {run.controller.solver:>14} {times.size:>8} {p99:>7.3f} "
                  f"{times.max():>8.3f} {metrics.get('fallback_ticks')!s:>8} "
                  f"{metrics.get('primary_task_stuck_ticks')!s:>6}", flush=True)  # fmt: skip
    qp.make_backend = original


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=("samples", "trajectory", "tasks"))
    p.add_argument("--n", type=int, default=500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--ticks", type=int, default=3100)
    p.add_argument("--solvers", default="")
    p.add_argument("--tasks", default="")
    p.add_argument(
        "--repeat", type=int, default=1, help="tasks: each QP call made N times, the fastest kept"
    )
    p.add_argument("--follow", action="store_true", help="trajectory: the twist follows it")
    p.add_argument(
        "--ramp",
        type=float,
        default=1.0,
        help="trajectory: the load ramps over this fraction of the ticks",
    )
    p.add_argument(
        "--rated",
        action="store_true",
        help="trajectory: tasks/campaign.toml's rated_load_n 30, accel_torque_margin 0.8",
    )
    p.add_argument(
        "--paper-weights",
        action="store_true",
        help="trajectory: arm_velocity_weight 1 (else 100, as admittance_feae)",
    )
    a = p.parse_args(argv)
    from wmm_qp.control.qp import DEFAULT_SOLVER, available_solvers

    if a.what == "tasks":
        solvers = a.solvers.split(",") if a.solvers else ["own"]
        names = a.tasks.split(",") if a.tasks else []
        paths = [Path(n) for n in names] or sorted((ROOT / "tasks").glob("*.toml"))
        tasks(paths, solvers, a.repeat)
        return 0
    solvers = a.solvers.split(",") if a.solvers else available_solvers()
    if DEFAULT_SOLVER in solvers:  # the default first
        solvers.remove(DEFAULT_SOLVER)
        solvers.insert(0, DEFAULT_SOLVER)
    if a.what == "samples":
        samples(a.n, a.seed, solvers)
    else:
        blocks = {} if a.paper_weights else dict(OPTIONS["stack"])
        if a.rated:
            blocks |= {"torque_headroom": {"rated_load_n": 30.0},
                       "acceleration_torque": {"margin": 0.8}}  # fmt: skip
        options = {"stack": blocks}
        trajectory(a.ticks, solvers, a.follow, options, a.ramp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
