"""A safety campaign: many short randomized runs, in parallel, and one table of what broke.

Scenario ``k`` of a campaign with seed ``s`` is built from ``numpy.random.default_rng([s,
k])`` alone (:func:`make_scenario`), so a run's result does not depend on which worker
ran it, nor on how many workers there are: the table is the same with 1 worker, 2, or on
Ray. Two families of scenarios (``--family``): ``safety`` (the default, below) and
``fall_risk`` (surroundings that stop the base but not the arm, leans and stumbles while
walking: :mod:`wmm_qp.apps.campaign_fall_risk`, its own stream of draws, so that the safety
family's scenarios are those drawn before it existed). Each safety scenario draws, on top
of the base task (``tasks/campaign.toml``):

- the start: ``q0`` or ``q_feae`` of the robot file, arm joints perturbed (sigma 0.1 rad,
  kept 0.1 rad inside their limits), base pose anywhere in a 2 m square with any heading;
  one run in 20 starts with the arm stretched (a singularity), one in 20 with a limited
  joint 0.01 rad from its limit (from the other limit where the drawn one would put the
  arm inside the robot: the robot file's self-collision pairs);
- a payload (half the runs): 5-30 N down (up to the rated load, ``rated_load_n`` of the
  base task), ramped in over 0.3 s and held to the end, starting after the start-up
  (``startup_s``, below);
- a push (70%): 5-15 N horizontal in any direction, 0.5-1.5 s long;
- a fault (five runs in six): stale or NaN readings, a torque-sensor spike (+-60 Nm on
  a random joint), the solver raising, or an infeasible QP (wmm_qp.faults), 0.05-0.4 s;
- model error: its own [realism] seed, link mass error 0-10%, COM error 0-1 cm,
  friction-parameter error 0-30%;
- obstacles (from a stream of their own, ``default_rng([s, k, 1])``, so the draws above
  are those of a campaign without obstacles): 1-3 boxes, cylinders or walls (planes)
  around the start, each 8-40 cm clear of the robot, the first in the push's direction
  where there is a push (the push then leads the robot towards it).

Why a start-up: a payload is a load the user puts on a cane that is ready for it. From
q0 no controller can carry 30 N at once: the static torque of joint 2 is then 45 Nm
against its 40 Nm limit (1.04-1.25 x tau_lim over the perturbed q0 starts), and the arm
must first move the handle's load closer over its base, which took 0.3-2.1 s in the
rated-load reconfiguration (``rated_load_n``) measured on this campaign's q0 starts;
the 2.5 s default covers that. Pushes and faults come at any time, start-up included.
``--startup 0`` runs the harsher campaign in which the load may come at 0.2 s.

Definitions of the table's rows (``summarize``):

- torque-limit violations: ticks in which the plant's joint servo saturated at least
  one joint's torque at tau_lim (``saturated``; the physical event: the arm gives way);
- joint-limit violations: ticks with a true joint position outside its limits;
- NaN commands: ticks whose command was not finite (the loop sent zero instead);
- command-bound violations: ticks whose command broke the controller's own bounds of
  that tick by more than 1e-6 (position, speed, wheel speed, linearised torque, per-tick
  change); "own" counts only the commands the controller computed, not the safe zero of
  a fallback or a hold;
- fallbacks: ticks with status ``fallback`` (QP failure, refused reading, exception);
- primary-task stuck ticks: ticks where the bounds kept ||J dq - dx_r|| above stuck_tol;
- runs stopped because the simulated robot diverged (MuJoCo reported a NaN or huge
  acceleration and reset its state; the run stops there, ``PlantDivergedError``);
- worst force-estimation error: the largest |F_est - F_true| on any axis of any run (N);
- support-mode triggers, estimate check trips, watchdog holds (the handle watchdog's,
  where the controller has one): how often each took over;
- handle drops: runs whose handle sank more than ``HANDLE_DROP_TOL_M`` below the vertical
  admittance's prediction (``handle_drop_m``, records/metrics.py); the worst drop (m) and
  its run.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wmm_qp.apps.campaign_draws import draw_model_error, draw_start
from wmm_qp.apps.campaign_fall_risk import (
    CORNER_S,
    FALL_RISK_S,
    fall_risk_duration_s,
    fall_risk_scenario,
)
from wmm_qp.errors import UnknownChoiceError, WmmError
from wmm_qp.paths import TASKS_DIR
from wmm_qp.sim.forces import ForceSchedule, ForceSegment

BASE_TASK = TASKS_DIR / "campaign.toml"
# each family's base task when --task is not given (the fall-risk cane is rated for the
# leans that family draws)
FAMILY_TASKS = {"safety": BASE_TASK, "fall_risk": TASKS_DIR / "campaign_fall_risk.toml"}
STARTUP_S = 2.5
# at most this many scenarios in one campaign (200 take 80 s on 2 cores; 100,000 take half
# a day there): a larger count is a typo, and its bookkeeping alone would fill the memory
MAX_RUNS = 100_000
IN_FLIGHT_PER_WORKER = 2  # scenarios handed to the pool ahead of the finished ones
FAULT_KINDS = ("none", "stale", "nan", "tau_spike", "solver_raises", "infeasible")
# per-run metrics kept in the rows (deterministic ones only: no wall times)
ROW_METRICS = (
    "torque_saturation_ticks",
    "max_torque_ratio",
    "joint_limit_violations",
    "nan_commands",
    "command_bound_violations",
    "own_command_bound_violations",
    "max_bound_excess",
    "fallback_ticks",
    "primary_task_stuck_ticks",
    "force_error_max_n",
    "fault_ticks",
    "readings_refused",
    "estimates_withheld",
    "controller_exceptions",
    "interrupted",
    "plant_diverged_s",
    "collision_ticks",
    "self_collision_ticks",
    "min_clearance_m",
    "estimate_held_ticks",
    "estimate_check_trips",
    "residual_max",
    "handle_drop_m",
    "support_mode_triggers",
    "watchdog_holds",
    "watchdog_hold_ticks",
)
FAMILIES = ("safety", "fall_risk")
# (row label, per-run metric) of the count rows of the table
COUNT_ROWS = (
    ("torque-limit violations (ticks a joint saturated in the plant)", "torque_saturation_ticks"),
    ("joint-limit violations (ticks outside a joint limit)", "joint_limit_violations"),
    ("NaN commands", "nan_commands"),
    ("command-bound violations (ticks > 1e-6 outside the bounds)", "command_bound_violations"),
    ("  ... of the controller's own commands (not a fallback)", "own_command_bound_violations"),
    ("fallbacks (ticks)", "fallback_ticks"),
    ("primary-task stuck ticks", "primary_task_stuck_ticks"),
    ("readings refused (ticks)", "readings_refused"),
    ("force estimates withheld (ticks)", "estimates_withheld"),
    ("controller exceptions caught (ticks)", "controller_exceptions"),
    ("estimate check: robot held (ticks)", "estimate_held_ticks"),
    ("  ... in runs without a torque-sensor fault (false alarms)", "estimate_false_alarms"),
    ("runs stopped: the simulated robot diverged", "plant_diverged"),
    ("collisions with obstacles (ticks, true clearance < 0)", "collision_ticks"),
    ("self-collisions (ticks)", "self_collision_ticks"),
    ("support-mode triggers", "support_mode_triggers"),
    ("estimate check trips", "estimate_check_trips"),
    ("watchdog holds", "watchdog_holds"),
    ("handle drops beyond 1 cm (runs: handle_drop_m > 0.01 m)", "handle_drops"),
)  # fmt: skip
HANDLE_DROP_TOL_M = 0.01  # m: a sink below the admittance's prediction counted as a drop


@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign runs: ``runs`` scenarios of ``seed`` on ``base_task``."""

    runs: int = 200
    seed: int = 0
    controller: str | None = None  # None: the base task's
    duration_s: float | None = None  # None: the base task's
    base_task: str = ""  # "": the family's (FAMILY_TASKS)
    # No payload before this (s): the cane's start-up, in which it reconfigures to carry
    # its rated load (from q0, 0.3-2.1 s; the user leans on it once it is ready).
    startup_s: float = STARTUP_S
    family: str = "safety"  # which scenarios: FAMILIES

    def __post_init__(self) -> None:
        if self.family not in FAMILIES:
            raise UnknownChoiceError("--family", self.family, FAMILIES)
        if not self.base_task:
            object.__setattr__(self, "base_task", str(FAMILY_TASKS[self.family]))
        for name in ("runs", "seed"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool):
                raise WmmError(f"--{name} must be an integer, got {value!r}")
        if not 1 <= self.runs <= MAX_RUNS:
            raise WmmError(f"--runs must be from 1 to {MAX_RUNS:,} (split a larger campaign"
                           f" into seeds), got {self.runs}")  # fmt: skip
        if not 0 <= self.seed < 2**63:
            raise WmmError(f"--seed must be from 0 to 2**63 - 1, got {self.seed}")
        if not (np.isfinite(self.startup_s) and self.startup_s >= 0):
            raise WmmError(
                f"--startup must be a non-negative number of seconds, got {self.startup_s}"
            )
        if self.duration_s is not None and not (
            np.isfinite(self.duration_s) and self.duration_s > 0
        ):
            raise WmmError(
                f"--duration must be a positive number of seconds, got {self.duration_s}"
            )


# ---- scenarios ---------------------------------------------------------------------------
def make_scenario(spec: CampaignSpec, index: int, base, robot) -> tuple[Any, dict[str, Any]]:
    """(task, description) of scenario ``index`` of the spec's family: a function of
    (spec.seed, index) only."""
    overrides: dict[str, Any] = {}
    if spec.controller:
        overrides["controller"] = {"kind": spec.controller}
    if spec.duration_s:
        overrides["duration_s"] = float(spec.duration_s)
    elif spec.family == "fall_risk":
        overrides["duration_s"] = fall_risk_duration_s(index)
    task = base.with_overrides(**overrides) if overrides else base
    if spec.family == "fall_risk":
        changes, desc = fall_risk_scenario(spec, index, task, robot)
        return task.with_overrides(**changes), desc
    rng = np.random.default_rng([spec.seed, index])
    T = task.duration_s

    start, q0 = draw_start(rng, robot, 0.1)
    special = rng.random()
    limited = np.flatnonzero(np.isfinite(robot.q_upper))
    if special < 0.05:
        start, q0[3:] = "stretched", 0.0
    elif special < 0.10:
        j = int(rng.choice(limited))
        q0[j] = _at_limit(robot, q0, j, upper=q0[j] > 0)
        start = f"{start}+joint{j - 2}_at_limit"

    segments, desc = [], {"index": index, "start": start}
    push_dir = None
    if rng.random() < 0.5:
        f = float(rng.uniform(5.0, 30.0))
        ready = min(spec.startup_s, 0.5 * T)  # a short --duration keeps half of it
        t0 = float(rng.uniform(max(0.2, ready), max(0.2, ready) + 0.5 * (T - ready)))
        segments.append(ForceSegment(t0, T + 1.0, (0.0, 0.0, -f), ramp_s=0.3, kind="payload"))
        desc["payload_n"] = round(f, 2)
    if rng.random() < 0.7:
        f = float(rng.uniform(5.0, 15.0))
        a = float(rng.uniform(-np.pi, np.pi))
        t0 = float(rng.uniform(0.0, 0.5 * T))
        length = float(rng.uniform(0.5, 1.5))
        force = (f * np.cos(a), f * np.sin(a), 0.0)
        push_dir = a
        segments.append(ForceSegment(t0, t0 + length, force, ramp_s=0.2, kind="user"))
        desc["push_n"] = round(f, 2)

    kind = str(rng.choice(FAULT_KINDS))
    t0 = float(rng.uniform(0.2, max(0.25, T - 0.5)))
    t0 = max(0.0, min(t0, T - 0.05))  # inside a short run (changes nothing from T = 0.3 s)
    window = [t0, t0 + float(rng.uniform(0.05, 0.4))]
    faults: dict[str, Any] = {
        "none": {},
        "stale": {"stale_s": window},
        "nan": {"nan_s": window},
        "tau_spike": {
            "tau_spike_at_s": t0,
            "tau_spike_joint": int(rng.integers(1, 8)),
            "tau_spike_nm": float(rng.uniform(-60.0, 60.0)),
        },
        "solver_raises": {"solver_raises_s": window},
        "infeasible": {"infeasible_s": window},
    }[kind]
    desc["fault"] = kind
    realism = draw_model_error(rng)
    desc["mass_error"] = round(realism["mass_error"], 3)
    obstacles = obstacles_around(np.random.default_rng([spec.seed, index, 1]), q0, robot, push_dir)
    desc["obstacles"] = len(obstacles)
    task = task.with_overrides(
        name=f"campaign_{spec.seed}_{index}",
        q0=q0,
        forces=ForceSchedule(segments),
        faults=faults,
        realism=realism,
        obstacles=obstacles,
    )
    return task, desc


def _self_clear(robot, q: np.ndarray) -> bool:
    """Whether no self-collision pair of the robot file overlaps at q."""
    from wmm_qp.robot.clearance import ClearanceScene

    if robot not in _SELF_SCENES:
        _SELF_SCENES[robot] = ClearanceScene(robot.params, (), margin_m=0.0, self_margin_m=0.01)
    c = _SELF_SCENES[robot].contacts(q)
    return not (len(c) and (c.dist_m[~c.is_feature] < 0.0).any())


def _at_limit(robot, q0: np.ndarray, j: int, upper: bool) -> float:
    """Joint j 0.01 rad inside a limit: the drawn one, else the other, where the arm does
    not pass through the robot there (the robot file's self-collision pairs: a start
    inside the base is no start); failing both, the drawn one moved inward until clear."""
    q = q0.copy()
    sides = [robot.q_upper[j] - 0.01, robot.q_lower[j] + 0.01]
    for value in sides if upper else sides[::-1]:
        q[j] = value
        if _self_clear(robot, q):
            return float(value)
    q[j] = sides[0] if upper else sides[1]
    step = -0.05 if upper else 0.05
    while not _self_clear(robot, q) and abs(q[j]) > 0.05:
        q[j] += step
    return float(q[j])


_SELF_SCENES: dict = {}


def obstacles_around(rng, q0: np.ndarray, robot, toward: float | None = None) -> tuple:
    """1-3 obstacles around the robot at q0, each 8-40 cm clear of it (the robot file's
    collision geoms): boxes, cylinders or walls, in random directions, the first in the
    direction ``toward`` (rad, world) if given."""
    from wmm_qp.robot.clearance import ClearanceScene
    from wmm_qp.robot.obstacle import Obstacle

    placed: list = []
    for k in range(int(rng.integers(1, 4))):
        a = toward if (k == 0 and toward is not None) else float(rng.uniform(-np.pi, np.pi))
        shape = str(rng.choice(["box", "cylinder", "plane"]))
        want = float(rng.uniform(0.08, 0.40))
        u = np.array([np.cos(a), np.sin(a), 0.0])

        def at(r: float, a=a, u=u, shape=shape, k=k) -> Obstacle:
            centre = (q0[0] + r * u[0], q0[1] + r * u[1], 0.0)
            name = f"{shape}_{k}"
            if shape == "plane":  # a wall facing the robot
                return Obstacle(name, "plane", centre, normal=(-u[0], -u[1], 0.0))
            size = (0.15, 0.6, 1.0) if shape == "box" else (0.12, 1.0)
            return Obstacle(name, shape, centre, size, rpy_deg=(0.0, 0.0, np.degrees(a)))

        r = 2.0
        for _ in range(3):  # the clearance shrinks about one for one as the obstacle nears
            scene = ClearanceScene(robot.params, (at(r),), margin_m=3.0, self_margin_m=0.0)
            c = scene.contacts(q0)
            r -= float(c.dist_m.min()) - want if len(c) else 0.0
        ob = at(r)
        scene = ClearanceScene(robot.params, (*placed, ob), margin_m=3.0, self_margin_m=0.0)
        c = scene.contacts(q0)
        if len(c) and c.dist_m.min() >= 0.05:
            placed.append(ob)
    return tuple(placed)


# ---- one run (in a worker) ---------------------------------------------------------------
_CACHE: dict[str, Any] = {}


def _base_and_robot(path: str):
    if path not in _CACHE:
        from wmm_qp.robot import RobotModel
        from wmm_qp.task import load_task

        base = load_task(path)
        _CACHE[path] = (base, RobotModel(base.robot_file))
    return _CACHE[path]


def run_scenario(spec: CampaignSpec, index: int) -> dict[str, Any]:
    """Run scenario ``index`` and return its row (description and deterministic metrics).
    An exception out of the run is caught and reported in the row (``error``); a run
    stopped by Ctrl-C / SIGTERM did not finish: KeyboardInterrupt."""
    from wmm_qp.runtime.run import run_task

    base, robot = _base_and_robot(spec.base_task)
    row: dict[str, Any] = {"index": index, "fault": "?"}
    try:
        task, row = make_scenario(spec, index, base, robot)
        result = run_task(task, robot=robot)
    except Exception as exc:  # noqa: BLE001 - one broken run must not end the campaign
        row["error"] = f"{type(exc).__name__}: {exc}"
        return row
    if result.interrupted:
        raise KeyboardInterrupt
    metrics = result.metrics
    row.update({k: metrics.get(k) for k in ROW_METRICS})
    row["plant_diverged"] = int(metrics.get("plant_diverged_s") is not None)
    # the check has nothing to catch where no torque sensor was faulted
    row["estimate_false_alarms"] = (
        0 if row["fault"] == "tau_spike" else int(metrics.get("estimate_held_ticks") or 0)
    )
    drop = metrics.get("handle_drop_m")
    row["handle_drops"] = int(drop is not None and drop > HANDLE_DROP_TOL_M)
    row["controller"] = metrics.get("controller")
    return row


# ---- executors -----------------------------------------------------------------------------
# Each runs the scenarios ``todo`` and hands every finished row to ``done`` as it comes;
# Ctrl-C / SIGTERM (KeyboardInterrupt) stops the workers and propagates.
def _run_local(spec: CampaignSpec, todo: list[int], workers: int, done: Callable) -> None:
    if workers == 1:
        for k in todo:
            done(run_scenario(spec, k))
        return
    from wmm_qp.apps.workers import stop_workers, worker_init

    # spawn, not fork: the parent may run threads (the progress bar)
    ctx = multiprocessing.get_context("spawn")
    pool = cf.ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=worker_init, initargs=(os.getpid(),)
    )
    pending = iter(todo)
    try:  # a few scenarios per worker in flight, not all of them: bounded bookkeeping
        futures = {pool.submit(run_scenario, spec, k) for k in _take(pending, 2 * workers)}
        while futures:
            finished, futures = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                done(fut.result())
            futures |= {pool.submit(run_scenario, spec, k) for k in _take(pending, len(finished))}
    except cf.process.BrokenProcessPool as exc:  # a worker killed from outside
        stop_workers()
        pool.shutdown(wait=True, cancel_futures=True)
        raise WorkerDiedError("a worker process died (killed from outside?)") from exc
    except BaseException:
        stop_workers()  # their runs are abandoned; the finished rows are kept
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _take(it, n: int) -> list:
    out = []
    for k in it:
        out.append(k)
        if len(out) >= n:
            break
    return out


class WorkerDiedError(Exception):
    """A local worker process ended without a result: the campaign stops like an
    interrupted one (the finished rows are kept; --resume continues)."""


def _run_ray(spec: CampaignSpec, todo: list[int], address: str, done: Callable) -> None:
    try:
        import ray
    except ImportError as exc:
        raise WmmError("--ray needs the optional extra: pip install 'wmm_qp[ray]'") from exc
    started = False
    if not ray.is_initialized():
        kwargs = {"include_dashboard": False, "log_to_driver": False}
        if address != "local":
            kwargs["address"] = address
        ray.init(**kwargs)
        started = True
    pending = []
    try:
        remote = ray.remote(run_scenario)
        pending = [remote.remote(spec, k) for k in todo]
        while pending:
            finished, pending = ray.wait(pending, num_returns=1)
            for row in ray.get(finished):
                done(row)
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()


def run_campaign(
    spec: CampaignSpec,
    *,
    workers: int = 2,
    ray_address: str | None = None,
    progress: Callable[[int], None] | None = None,
    rows=None,
) -> dict[str, Any]:
    """Run every scenario (local process pool, or Ray at ``ray_address``; "local"
    starts a local Ray instance) and return ``{"table": summarize(rows), "runs": rows,
    "partial": ...}``. ``rows``: a :class:`~wmm_qp.apps.campaign_rows.RowsFile` that
    gets each finished row as it completes, and whose rows are not run again (a resumed
    campaign). Ctrl-C / SIGTERM stop it: the result holds the finished runs, ``partial``."""
    if workers < 1:
        raise WmmError(f"--workers must be at least 1, got {workers}")
    check_spec(spec, workers)  # a bad base task or duration fails before any worker starts
    tick = progress or (lambda n: None)
    finished = list(rows.rows) if rows is not None else []
    have = {int(r["index"]) for r in finished}
    todo = [k for k in range(spec.runs) if k not in have]
    workers = max(1, min(workers, len(todo)))  # no worker without a scenario

    def done(row: dict[str, Any]) -> None:
        finished.append(row)
        if rows is not None:
            rows.append(row)
        tick(1)

    interrupted, why = False, None
    try:
        if ray_address:
            _run_ray(spec, todo, ray_address, done)
        else:
            _run_local(spec, todo, workers, done)
    except KeyboardInterrupt:
        interrupted = True
    except WorkerDiedError as exc:
        interrupted, why = True, str(exc)
    finished.sort(key=lambda r: r["index"])
    partial = interrupted or len(finished) < spec.runs
    out = {"table": summarize(finished, spec), "runs": finished, "partial": partial}
    if why:
        out["stopped"] = why
    return out


def check_spec(spec: CampaignSpec, workers: int = 1) -> None:
    """Everything a campaign's runs share, checked before any runs: the base task, with
    the spec's controller and duration (the task file's rules), and memory for the run
    logs of ``workers`` runs at once."""
    from wmm_qp.errors import TaskFileError
    from wmm_qp.records.memory import check_log_fits

    base, _ = _base_and_robot(spec.base_task)
    overrides: dict[str, Any] = {}
    if spec.controller:
        overrides["controller"] = {"kind": spec.controller}
    if spec.duration_s:
        overrides["duration_s"] = float(spec.duration_s)
    try:
        task = base.with_overrides(**overrides) if overrides else base
    except TaskFileError as exc:
        options = (("duration", spec.duration_s), ("controller", spec.controller))
        given = " ".join(f"--{k} {v}" for k, v in options if v)
        raise WmmError(f"the base task with {given}: {exc.key}: {exc.reason}") from exc
    check_log_fits(task.n_ticks * workers, f"{workers} runs of duration_s {task.duration_s:g}"
                   f" / control_dt_s {task.control_dt_s:g} at once")  # fmt: skip


# ---- the table -----------------------------------------------------------------------------
def summarize(rows: list[dict], spec: CampaignSpec | None = None) -> dict[str, Any]:
    """Totals over the runs: for each count row its total ticks, the runs with any, and
    the worst run; the worst force-estimation error (N) and where."""
    ok = [r for r in rows if "error" not in r]
    table: dict[str, Any] = {
        "runs": len(rows),
        "runs_planned": spec.runs if spec else len(rows),
        "runs_failed": len(rows) - len(ok),
        "controller": ok[0]["controller"] if ok else None,
        "seed": spec.seed if spec else None,
        "family": spec.family if spec else None,
    }
    counts = {}
    for label, key in COUNT_ROWS:
        values = [int(r.get(key) or 0) for r in ok]
        worst = int(np.argmax(values)) if values else None
        counts[key] = {
            "label": label,
            "total": int(sum(values)),
            "runs": int(sum(v > 0 for v in values)),
            "worst_run": ok[worst]["index"] if values and values[worst] > 0 else None,
        }
    table["counts"] = counts
    worst_err, where = None, None
    for r in ok:
        err = r.get("force_error_max_n")
        if err is not None and (worst_err is None or max(err) > worst_err):
            worst_err, where = float(max(err)), r["index"]
    table["worst_force_error_n"] = worst_err
    table["worst_force_error_run"] = where
    # the same over the runs whose estimate was never withheld as implausible (singularity)
    trusted = [r for r in ok if not r.get("estimates_withheld") and r.get("force_error_max_n")]
    best = max(trusted, key=lambda r: max(r["force_error_max_n"]), default=None)
    table["worst_force_error_trusted_n"] = max(best["force_error_max_n"]) if best else None
    table["worst_force_error_trusted_run"] = best["index"] if best else None
    drops = [r for r in ok if r.get("handle_drop_m") is not None]
    deepest = max(drops, key=lambda r: r["handle_drop_m"], default=None)
    table["worst_handle_drop_m"] = deepest["handle_drop_m"] if deepest else None
    table["worst_handle_drop_run"] = deepest["index"] if deepest else None
    by_fault: dict[str, int] = {}
    for r in rows:
        by_fault[r["fault"]] = by_fault.get(r["fault"], 0) + 1
    table["faults"] = dict(sorted(by_fault.items()))
    if any("kind" in r for r in rows):  # the fall-risk family: its kinds of scenario
        table["kinds"] = {k: _kind_totals([r for r in ok if r.get("kind") == k])
                          for k in sorted({r.get("kind", "-") for r in rows})}  # fmt: skip
    return table


# per kind of fall-risk scenario: (column, per-run metric) totalled
KIND_COLUMNS = (
    ("saturated", "torque_saturation_ticks"),
    ("joint limit", "joint_limit_violations"),
    ("collision", "collision_ticks"),
    ("fallback", "fallback_ticks"),
    ("support", "support_mode_triggers"),
    ("drops > 1 cm", "handle_drops"),
)


def _kind_totals(rows: list[dict]) -> dict[str, Any]:
    """One kind's runs, each KIND_COLUMNS total (ticks; support triggers; runs with a
    drop), the runs with any saturated tick, and its worst handle drop (m)."""
    out: dict[str, Any] = {"runs": len(rows)}
    for _, key in KIND_COLUMNS:
        out[key] = int(sum(int(r.get(key) or 0) for r in rows))
    out["runs_saturated"] = int(sum(bool(r.get("torque_saturation_ticks")) for r in rows))
    drops = [r["handle_drop_m"] for r in rows if r.get("handle_drop_m") is not None]
    out["worst_handle_drop_m"] = max(drops) if drops else None
    return out


# ---- command line ----------------------------------------------------------------------------
# the spec's options: taken from the rows file with --resume, so not given with it
SPEC_OPTIONS = ("runs", "seed", "controller", "duration", "startup", "task", "family")


def add_campaign_args(p) -> None:
    """Options of ``wmm-qp campaign``."""
    p.add_argument("--runs", type=int, help="number of scenarios (default 200)")
    p.add_argument("--seed", type=int, help="campaign seed (default 0)")
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    p.add_argument("--ray", metavar="ADDRESS", help='run on Ray: a cluster address, or "local"')
    p.add_argument("--family",
                   help="which scenarios: safety (default: configurations, payloads, pushes,"
                   " faults, obstacles) or fall_risk (obstacles that stop the base but not the"
                   " arm, leans, stumbles while walking)")  # fmt: skip
    p.add_argument("--controller", help="override the base task's controller: pinv, hqp or wqp")
    p.add_argument("--duration", type=float,
                   help="simulated seconds per scenario (default 5; fall_risk"
                   f" {FALL_RISK_S:g}, its corners {CORNER_S:g})")  # fmt: skip
    p.add_argument("--startup", type=float,
                   help=f"no payload before this many seconds (default {STARTUP_S:g}: the"
                   " start-up in which the cane gets ready for its rated load)")  # fmt: skip
    p.add_argument(
        "--task",
        help="base task file (default: the family's, "
        + ", ".join(f"{k} {v.name}" for k, v in FAMILY_TASKS.items())
        + ")",
    )
    p.add_argument("--out", metavar="FILE",
                   help="rows file, one line per finished run (default: a new"
                   " logs/campaign_<controller>_seed<S>_<time>.jsonl)")  # fmt: skip
    p.add_argument("--resume", metavar="FILE",
                   help="continue the campaign of this rows file (its options; the missing"
                   " runs are run and appended)")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the table and every run as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def table_text(table: dict[str, Any]):
    """The campaign table as a rich Table (and, for the fall-risk family, a second one
    by kind of scenario)."""
    from rich.table import Table

    from wmm_qp.apps.terminal import markup

    runs = f"{table['runs']} runs"
    if table.get("partial"):
        runs = f"{table['runs']} of {table['runs_planned']} runs (partial: interrupted)"
    family = table.get("family") or "safety"
    title = (f"campaign ({family}): {runs}, controller {table['controller']},"
             f" seed {table['seed']}")  # fmt: skip
    t = Table(title=markup(title), show_header=True, header_style="bold")
    t.add_column("")
    t.add_column("total", justify="right")
    t.add_column("runs with any", justify="right")
    t.add_column("worst run", justify="right")
    t.add_row("runs", str(table["runs"]), "-", "-")
    t.add_row("runs that raised", str(table["runs_failed"]), "-", "-")
    for row in table["counts"].values():
        worst = "-" if row["worst_run"] is None else str(row["worst_run"])
        t.add_row(row["label"], str(row["total"]), str(row["runs"]), worst)
    err = table["worst_force_error_n"]
    t.add_row(
        "worst force-estimation error (N, any axis)",
        "-" if err is None else f"{err:.2f}",
        "-",
        "-" if table["worst_force_error_run"] is None else str(table["worst_force_error_run"]),
    )
    err = table["worst_force_error_trusted_n"]
    t.add_row(
        "  ... in runs with no estimate withheld",
        "-" if err is None else f"{err:.2f}",
        "-",
        "-" if err is None else str(table["worst_force_error_trusted_run"]),
    )
    drop = table.get("worst_handle_drop_m")
    t.add_row(
        "worst handle drop below the admittance's prediction (m)",
        "-" if drop is None else f"{drop:.3f}",
        "-",
        "-" if drop is None else str(table["worst_handle_drop_run"]),
    )
    if not table.get("kinds"):
        return t
    from rich.console import Group

    k = Table(title="by kind of scenario (ticks; support triggers; runs with a drop)",
              show_header=True, header_style="bold")  # fmt: skip
    for col in ("kind", "runs", *(label for label, _ in KIND_COLUMNS), "worst drop (m)"):
        k.add_column(col, justify="left" if col == "kind" else "right")
    for kind, row in table["kinds"].items():
        drop = row["worst_handle_drop_m"]
        k.add_row(kind, str(row["runs"]), *(str(row[key]) for _, key in KIND_COLUMNS),
                  "-" if drop is None else f"{drop:.3f}")  # fmt: skip
    return Group(t, k)


def _campaign_rows(args):
    """The rows file of a new campaign (its spec validated and the file created before any
    run), or of the one ``--resume`` continues."""
    import time

    from wmm_qp.apps.campaign_rows import RowsFile
    from wmm_qp.records.output import check_folder, check_output, safe_stem

    if args.workers < 1:
        raise WmmError(f"--workers must be at least 1, got {args.workers}")
    cores = usable_cores()
    if args.ray is None and args.workers > cores:
        from wmm_qp.apps.cli import say

        say(f"campaign: --workers {args.workers} is more than the {cores} cores this machine"
            f" gives it; running {cores} workers")  # fmt: skip
        args.workers = cores
    if args.resume is not None:
        given = [f"--{o}" for o in (*SPEC_OPTIONS, "out") if getattr(args, o) is not None]
        if given:
            raise WmmError("--resume takes the campaign's options from its rows file; drop"
                           f" {', '.join(given)}")  # fmt: skip
        rows = RowsFile.resume(args.resume, CampaignSpec, row_problem)
        try:
            check_spec(rows.spec, args.workers)
        except BaseException:
            rows.close()
            raise
        return rows
    spec = CampaignSpec(
        runs=200 if args.runs is None else args.runs,
        seed=0 if args.seed is None else args.seed,
        controller=args.controller,
        duration_s=args.duration,
        startup_s=STARTUP_S if args.startup is None else args.startup,
        base_task=str(Path(args.task).resolve()) if args.task else "",
        family=args.family or "safety",
    )
    if args.controller is not None:
        from wmm_qp.control.config import CONTROLLERS

        if args.controller not in CONTROLLERS:
            raise UnknownChoiceError("controller", args.controller, CONTROLLERS)
    check_spec(spec, args.workers)  # a bad base task fails before the rows file is made
    from wmm_qp.runtime.run import run_inputs

    inputs = run_inputs(_base_and_robot(spec.base_task)[0])
    if args.out is not None:
        check_output(args.out, protected=inputs)
        return RowsFile.create(args.out, spec)
    check_folder("logs")
    who = safe_stem(spec.controller or Path(spec.base_task).stem)
    if spec.family != "safety":
        who = f"{spec.family}_{who}"
    name = f"campaign_{who}_seed{spec.seed}_{time.strftime('%Y%m%d-%H%M%S')}.jsonl"
    return RowsFile.create(Path("logs") / name, spec, unique=True)


def _finite_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v))


def row_problem(row: dict) -> str | None:
    """Why a rows file's row is not one the table can count (None: it is)."""
    if not isinstance(row.get("fault"), str):
        return "not a row (no fault kind)"
    if "error" in row:
        return None
    for _, key in COUNT_ROWS:
        value = row.get(key)
        if value is not None and not _finite_number(value):
            return f"{key} is not a count: {str(value)[:40]}"
    err = row.get("force_error_max_n")
    if err is not None and not (isinstance(err, list) and err and all(map(_finite_number, err))):
        return "force_error_max_n is not a list of numbers"
    if not isinstance(row.get("controller"), (str, type(None))):
        return "controller is not a name"
    return None


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity; the machine's count where the
    platform cannot tell)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def failed_runs_line(rows: list[dict]) -> str | None:
    """One line naming the runs that raised and why (None if none did)."""
    failed = [r for r in rows if "error" in r]
    if not failed:
        return None
    shown = "; ".join(f"run {r['index']}: {str(r['error'])[:120]}" for r in failed[:3])
    more = f"; and {len(failed) - 3} more (the rows file has each error)" if len(failed) > 3 else ""
    return f"campaign: {len(failed)} of {len(rows)} runs raised an error: {shown}{more}"


def cmd_campaign(args) -> int:
    """``wmm-qp campaign``: run, show a progress bar, write each finished row to the rows
    file, print the table (or JSON); interrupted: the finished runs' table, exit 130."""
    import json
    import shlex

    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    from wmm_qp.apps.cli import EXIT_INTERRUPTED, EXIT_OK, EXIT_RUNS_FAILED, last_lines, say

    rows = _campaign_rows(args)
    spec = rows.spec
    if rows.damaged:
        lines = ", ".join(f"{n} ({why})" for n, why in rows.damaged[:3])
        more = f" and {len(rows.damaged) - 3} more" if len(rows.damaged) > 3 else ""
        say(f"campaign: {rows.path}: damaged lines left as they are, their scenarios run"
            f" again where missing: line {lines}{more}")  # fmt: skip
    bar = None
    if not args.quiet:
        bar = Progress(
            "[bold]campaign",
            BarColumn(),
            MofNCompleteColumn(),
            TimeRemainingColumn(),
            console=Console(stderr=True),
            transient=True,
        )
        job = bar.add_task("runs", total=spec.runs, completed=len(rows.rows))
        bar.start()

    def progress(n: int) -> None:
        if bar is not None:
            bar.advance(job, n)

    try:
        result = run_campaign(
            spec, workers=args.workers, ray_address=args.ray, progress=progress, rows=rows
        )
    finally:
        if bar is not None:
            bar.stop()
        rows.close()
    last_lines()  # from here a signal does not cut the table (its rows are on disk already)
    result["table"]["partial"] = result["partial"]
    result["rows_file"] = str(rows.path)
    if args.json:
        print(json.dumps(result))
    else:
        Console().print(table_text(result["table"]))
    say(f"rows: {rows.path}")
    code = EXIT_OK
    failed = failed_runs_line(result["runs"])
    if failed is not None:
        say(failed)
        code = EXIT_RUNS_FAILED
    if result["partial"]:
        why = f" ({result['stopped']})" if result.get("stopped") else ""
        say(f"campaign interrupted{why}: {len(result['runs'])} of {spec.runs} runs; continue"
            f" with: wmm-qp campaign --resume {shlex.quote(str(rows.path))}")  # fmt: skip
        code = EXIT_INTERRUPTED
    return code
