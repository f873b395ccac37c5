"""Running a task to the end: the loop around :class:`~wmm_qp.runtime.pipeline.Pipeline`,
the recording, signals, and the run's result.

Interruption (Ctrl-C, SIGTERM, SIGHUP) is not an error: the loop stops between ticks, the
recording is closed with what ran, and the metrics say ``interrupted: true`` (a run
stopped before its first tick leaves no recording); a second signal while a tick still
runs stops it at once (the ticks before it are kept). A simulated robot that goes
numerically unstable (``PlantDivergedError``) stops the run at that tick
(``plant_diverged_s``, and ``plant_diverged_cause`` in the meta). Any other exception out
of the loop stops the run the same way and then propagates. A recording that cannot be
written (full disk) does not stop the run: ``RunResult.recording_error`` says why, the
file keeps its complete prefix. A run whose log cannot fit in memory is refused before
anything is built (:func:`wmm_qp.records.memory.check_log_fits`).
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wmm_qp.errors import PlantDivergedError
from wmm_qp.records.memory import check_log_fits
from wmm_qp.records.metrics import compute_metrics
from wmm_qp.records.output import release
from wmm_qp.records.runlog import RunLog
from wmm_qp.robot import RobotModel
from wmm_qp.runtime.handle_watchdog import watchdog_acts
from wmm_qp.runtime.heap import frozen_heap
from wmm_qp.runtime.pipeline import Pipeline
from wmm_qp.runtime.simulation import Simulation
from wmm_qp.runtime.task_check import check_task
from wmm_qp.signals import SIGNALS as _SIGNALS
from wmm_qp.signals import StopRequest as _StopRequest
from wmm_qp.sim.plant_model import contact_part_names
from wmm_qp.task import Task, overload_ratio

# the loop hands the recorder its ticks every this much simulated time; the recorder
# sends what it holds at most every send_interval_s of wall-clock time (a fast run does
# not spend its time in many small batches), the first at once
FLUSH_PERIOD_S = 0.25


@dataclass
class RunResult:
    log: RunLog
    metrics: dict[str, Any]
    rrd_path: Path | None = None
    interrupted: bool = False
    extra: dict[str, Any] = field(default_factory=dict)
    recording_error: str | None = None  # the recording stopped short (full disk, I/O error)


@contextmanager
def _signals_deferred():
    """Ignore SIGINT, SIGTERM and SIGHUP for the duration (main thread only)."""
    try:
        previous = {s: signal.signal(s, signal.SIG_IGN) for s in _SIGNALS}
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _limits_json(a: np.ndarray) -> list[float | None]:
    return [None if not np.isfinite(v) else float(v) for v in a]


def run_meta(task: Task, robot: RobotModel, observer_kind: str | None) -> dict[str, Any]:
    """What the metrics need besides the columns; JSON-serialisable."""
    return {
        "task": task.name,
        "task_path": str(task.path) if task.path else None,
        "mode": task.mode,
        "controller": task.controller.kind if task.mode != "hold" else None,
        # eq. 2 solves no QP: a pinv run has no backend to report
        "solver": task.controller.solver
        if task.mode != "hold" and task.controller.kind != "pinv"
        else None,
        "observer": observer_kind,
        "control_dt_s": task.control_dt_s,
        "duration_s": task.duration_s,
        "tau_lim_nm": robot.params.tau_lim_nm.tolist(),
        "w_tau": robot.params.w_tau.tolist(),
        "q_lower": _limits_json(robot.q_lower),
        "q_upper": _limits_json(robot.q_upper),
        "K_d": list(task.admittance.K_d) if task.admittance.enabled else None,
        "B_d": list(task.admittance.B_d) if task.admittance.enabled else None,
        "M_d": list(task.admittance.M_d) if task.admittance.enabled else None,
        "q0": [float(v) for v in task.q0],
        "feae": {"enabled": task.feae.enabled, "delta": list(task.feae.delta)},
        "forces": [s.as_table() for s in task.forces.segments],
        "faults": task.faults.as_table() if task.faults.any else None,
        "stack": _stack_table(task),
        "obstacles": [
            {
                "name": o.name,
                "shape": o.shape,
                "pos_m": list(o.pos_m),
                "size_m": list(o.size_m),
                "quat_wxyz": o.quat_wxyz.tolist(),
            }
            for o in task.obstacles
        ],
        "support_mode": task.support.enabled and task.admittance.enabled and task.mode != "hold",
        "watchdog": watchdog_acts(task),
        # an overload experiment (allow_overload): its peak force over the rated support load
        "overload_ratio": overload_ratio(task, robot.params.rated_support_load_n)
        if task.allow_overload
        else None,
        "contact_parts": contact_part_names(robot),
        "interrupted": False,
    }


def _stack_table(task: Task) -> dict[str, Any] | None:
    if task.mode == "hold":
        return None
    from wmm_qp.control.stack_spec import StackSpec, stack_for

    if task.stack is not None and not isinstance(task.stack, StackSpec):
        return task.stack.as_table()  # a Stack built in Python
    return stack_for(task.stack, task.controller.kind).as_table()


def run_inputs(task: Task) -> tuple[Path | None, ...]:
    """The files a run reads, never written: the task, every file it names (a csv force
    profile), the robot's parameters, its model and the files the model names (meshes,
    included files)."""
    from wmm_qp.robot import RobotParams

    try:
        mjcf = RobotParams.load(task.robot_file).mjcf_path
    except Exception:  # noqa: BLE001 - a broken robot file fails later, with its own error
        mjcf = None
    return (task.path, *task.inputs, task.robot_file, mjcf, *model_files(mjcf))


def model_files(mjcf: Path | None) -> tuple[Path, ...]:
    """The files an MJCF names (``file`` attributes: meshes, textures, includes), resolved
    as MuJoCo does (against ``<compiler meshdir / texturedir / assetdir>``)."""
    import xml.etree.ElementTree as ET

    if mjcf is None:
        return ()
    try:
        root = ET.parse(mjcf).getroot()
    except (OSError, ET.ParseError):
        return ()
    compiler = root.find("compiler")
    dirs = {k: compiler.get(k) for k in ("meshdir", "texturedir", "assetdir")} if (
        compiler is not None) else {}  # fmt: skip
    out = []
    for el in root.iter():
        name = el.get("file")
        if not name:
            continue
        sub = {"mesh": "meshdir", "hfield": "meshdir", "skin": "meshdir",
               "texture": "texturedir"}.get(el.tag)  # fmt: skip
        folder = "" if el.tag == "include" else (dirs.get(sub) or dirs.get("assetdir") or "")
        out.append((mjcf.parent / folder / name).resolve())
    return tuple(out)


def run_task(
    task: Task,
    *,
    rrd_path: str | Path | None = None,
    overwrite: bool = False,
    unique: bool = False,
    progress: Callable[[int, int], None] | None = None,
    robot: RobotModel | None = None,
    live=None,
    tick_hooks: tuple[Callable[[int, RunLog], None], ...] = (),
    external_force=None,
) -> RunResult:
    """Run a task to the end (or to Ctrl-C / SIGTERM), recording if ``rrd_path`` is set.

    Interruption is not an error: the log and the recording hold what ran, and the
    metrics say ``interrupted: true``. Neither is a simulated robot that goes unstable
    (``PlantDivergedError``, e.g. pinv driving the stretched arm): the run stops at that
    tick and the metrics give its time, ``plant_diverged_s``. Any other exception out of
    the loop stops the run the same way (the recording is closed, marked interrupted,
    with the error in its meta), then propagates. Nothing is written before the pipeline
    is built, so a bad task (unknown solver, ...) leaves no file behind.

    ``live`` (a :class:`~wmm_qp.records.live_stream.LiveStream`) streams the recording
    to a viewer while it is written; ``tick_hooks`` are called after every tick with
    ``(i, log)`` (e.g. :class:`~wmm_qp.runtime.pacing.RealTimePacer`, a viewer's sync);
    ``external_force`` (``force_world_n(t_s)``) adds a force at the handle to the task's
    (:mod:`wmm_qp.runtime.external_force`).

    The recording is created exclusively (an existing ``rrd_path`` is refused unless
    ``overwrite``; ``unique`` takes the next free numbered name; the task and robot files
    are never written); ``RunResult.rrd_path`` is the file written.
    """
    ticks_from = f"duration_s {task.duration_s:g} / control_dt_s {task.control_dt_s:g}"
    check_log_fits(task.n_ticks, ticks_from)
    task = check_task(task)
    # from here a signal only sets stop.signum, set-up included: one landing in a compiled
    # module's import or initialisation would break it (an ImportError, not an interrupt)
    with _StopRequest().installed() as stop:
        sim, log = _simulation(task, robot or RobotModel(task.robot_file), external_force)
        recording = {"overwrite": overwrite, "unique": unique, "live": live}
        recorder, interrupted, failure = _ticks_recorded(
            sim, log, stop, rrd_path, recording, progress, tick_hooks
        )
    log.meta["interrupted"] = interrupted
    sim.complete(log)
    with _signals_deferred():  # a second Ctrl-C must not cut the closing of the file
        metrics = compute_metrics(log)
        recording_error, kept = _close_recording(recorder, log, metrics, interrupted)
    if failure is not None:
        raise failure
    return RunResult(
        log=log,
        metrics=metrics,
        rrd_path=recorder.path if kept else None,
        interrupted=interrupted,
        recording_error=recording_error,
    )


def _simulation(task: Task, robot: RobotModel, external_force) -> tuple[Simulation, RunLog]:
    """The run's simulation (its pipeline on the task's plant) and its empty log."""
    sim = Simulation(Pipeline(task, robot))
    if external_force is not None:
        from wmm_qp.runtime.external_force import with_external_force

        with_external_force(sim.plant, external_force)
    observer_kind = task.observer.kind if sim.pipe.observer is not None else None
    meta = run_meta(task, robot, observer_kind)
    if sim.pipe.ready is not None:  # a blind start: the arm bends out first, for this long
        meta["ready_move_s"] = sim.pipe.ready.move.duration_s
    return sim, RunLog(capacity=task.n_ticks, meta=meta)


def _ticks_recorded(sim: Simulation, log: RunLog, stop: _StopRequest, rrd_path, recording,
                    progress, hooks):  # fmt: skip
    """The recording opened (unless a signal came first) and the ticks run; returns the
    recorder (None: none), whether the run was interrupted and the exception that stopped
    it (None: none; the log's meta has its ``error``)."""
    recorder = None
    try:
        if rrd_path is not None and stop.signum is None:
            recorder = _recorder(sim.pipe.task, sim.robot_true, log, rrd_path, **recording)
        # a tick is short: the loop stops at the next one; should one hang, a second
        # signal ends it at once (the log keeps the ticks before it)
        stop.second_interrupts = True
        with frozen_heap():
            return recorder, _run_ticks(sim, log, recorder, stop, progress, hooks), None
    except KeyboardInterrupt:  # outside the main thread's handler (e.g. in a worker)
        return recorder, True, None
    except Exception as exc:  # noqa: BLE001 - closed like an interruption, then re-raised
        log.meta["error"] = f"{type(exc).__name__}: {exc}"
        return recorder, True, exc


def _recorder(task: Task, robot: RobotModel, log: RunLog, rrd_path, overwrite, unique, live):
    """The run's recording, created exclusively (the run's input files protected)."""
    from wmm_qp.records.recording import Recorder

    return Recorder(
        rrd_path,
        robot,
        log.meta,
        overwrite=overwrite,
        unique=unique,
        protected=run_inputs(task),
        live=live,
    )


def _close_recording(recorder, log: RunLog, metrics: dict, interrupted: bool):
    """The last rows and the metrics into the recording, closed; returns why it stopped
    short (None: it did not) and whether a file is kept (none for a run stopped before
    its first tick)."""
    if recorder is None:
        return None, False
    recorder.append(log, recorder.rows_appended, log.n)
    recorder.close(metrics, interrupted=interrupted)
    release(recorder.path)  # no longer a live run's file
    if log.n == 0:  # stopped before its first tick: nothing to keep
        recorder.path.unlink(missing_ok=True)
    return recorder.failure and recorder.failure.reason, log.n > 0


def _run_ticks(
    sim: Simulation, log: RunLog, recorder, stop: _StopRequest, progress, hooks=()
) -> bool:
    """Tick until the end, a stop request (returns True) or a diverged plant."""
    task = sim.pipe.task
    flush_every = max(1, int(round(FLUSH_PERIOD_S / task.control_dt_s)))
    for i in range(task.n_ticks):
        if stop.signum is not None:
            return True
        try:
            sim.tick(i, log)
        except PlantDivergedError as exc:  # the row of that tick is logged; stop there
            log.meta["plant_diverged_s"] = exc.t_s
            forces = task.forces
            f_then = forces.force_at(exc.t_s) if len(forces) else None
            on_bodies = {b: forces.force_on(exc.t_s, b) for b in forces.bodies}
            log.meta["plant_diverged_cause"] = divergence_cause(sim.robot_true, log, f_then,
                                                                on_bodies)  # fmt: skip
            return False
        if recorder is not None and log.n - recorder.rows_appended >= flush_every:
            sim.complete(log)
            recorder.append(log, recorder.rows_appended, log.n)
        if progress is not None:
            progress(i + 1, task.n_ticks)
        for hook in hooks:
            hook(i, log)
    return False


def divergence_cause(
    robot: RobotModel,
    log: RunLog,
    f_then: np.ndarray | None = None,
    on_bodies: dict[str, np.ndarray] | None = None,
) -> str:
    """Why the simulated robot most likely diverged: an external force on the handle (the
    last logged one, or ``f_then``, the force at the divergence, whichever is larger) or
    on another body of the arm (``on_bodies``, at the divergence) that the joint torque
    limits cannot hold at the last logged configuration, the largest such; or else the
    commands it was given."""
    i = log.n - 1
    if i < 0:
        return "the commands drove it unstable"
    f = np.nan_to_num(log.data["f_true_world_n"][i])
    if f_then is not None and np.linalg.norm(f_then) > np.linalg.norm(f):
        f = np.asarray(f_then, dtype=float)
    q = log.data["q"][i]
    if not np.isfinite(q).all():
        return "the commands drove it unstable"
    tau_lim = np.asarray(robot.params.tau_lim_nm, dtype=float)
    loads = []  # (ratio to the limit, joint, |f|, where)
    if np.isfinite(f).all() and np.any(f):
        tau = robot.jacobian(q)[:3, robot.nq - robot.n_arm :].T @ f  # the arm's static load
        ratio = np.abs(tau) / tau_lim
        j = int(np.argmax(ratio))
        loads.append((float(ratio[j]), j, float(np.linalg.norm(f)), "the handle"))
    for body, f_body in (on_bodies or {}).items():
        if np.isfinite(f_body).all() and np.any(f_body):
            ratio = np.abs(_body_jacobian(robot, q, body)[:, robot.nq - robot.n_arm :].T
                           @ f_body) / tau_lim  # fmt: skip
            j = int(np.argmax(ratio))
            loads.append((float(ratio[j]), j, float(np.linalg.norm(f_body)), body))
    if not loads or max(loads)[0] <= 1.0:
        return "the commands drove it unstable"
    ratio, j, norm, where = max(loads)
    return (
        f"under an external force of {norm:.3g} N on {where}, {ratio:.3g}"
        f" times what joint {j + 1}'s torque limit can hold"
    )


def _body_jacobian(robot: RobotModel, q: np.ndarray, body: str) -> np.ndarray:
    """3 x nv: the world-frame Jacobian of a body's origin at q (MuJoCo)."""
    import mujoco

    m = robot.mj_model
    d = mujoco.MjData(m)
    d.qpos[: q.size] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    jac = np.zeros((3, m.nv))
    mujoco.mj_jacBody(m, d, jac, None, m.body(body).id)
    return jac
