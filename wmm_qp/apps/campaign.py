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
from typing import Any

import numpy as np

from wmm_qp.apps.campaign_fall_risk import fall_risk_duration_s, fall_risk_scenario
from wmm_qp.apps.campaign_safety import safety_scenario
from wmm_qp.errors import UnknownChoiceError, WmmError
from wmm_qp.paths import TASKS_DIR

BASE_TASK = TASKS_DIR / "campaign.toml"
# each family's base task when --task is not given (the fall-risk cane is rated for the
# leans that family draws)
FAMILY_TASKS = {"safety": BASE_TASK, "fall_risk": TASKS_DIR / "campaign_fall_risk.toml"}
STARTUP_S = 2.5
# at most this many scenarios in one campaign (200 take 80 s on 2 cores; 100,000 take half
# a day there): a larger count is a typo, and its bookkeeping alone would fill the memory
MAX_RUNS = 100_000
IN_FLIGHT_PER_WORKER = 2  # scenarios handed to the pool ahead of the finished ones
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
    draw = fall_risk_scenario if spec.family == "fall_risk" else safety_scenario
    changes, desc = draw(spec, index, task, robot)
    return task.with_overrides(**changes), desc


# ---- one run (in a worker) ---------------------------------------------------------------
_CACHE: dict[str, Any] = {}


def base_and_robot(path: str):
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

    base, robot = base_and_robot(spec.base_task)
    row: dict[str, Any] = {"index": index, "fault": "?"}
    try:
        task, row = make_scenario(spec, index, base, robot)
        result = run_task(task, robot=robot)
    except Exception as exc:  # noqa: BLE001 - one broken run must not end the campaign
        row["error"] = f"{type(exc).__name__}: {exc}"
        return row
    if result.interrupted:
        raise KeyboardInterrupt
    return scenario_row(row, result.metrics)


def scenario_row(desc: dict[str, Any], metrics: dict[str, Any]) -> dict[str, Any]:
    """A scenario's row: its description with the run's deterministic metrics."""
    row = dict(desc)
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
        futures = {
            pool.submit(run_scenario, spec, k)
            for k in _take(pending, IN_FLIGHT_PER_WORKER * workers)
        }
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

    base, _ = base_and_robot(spec.base_task)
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


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity; the machine's count where the
    platform cannot tell)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1
