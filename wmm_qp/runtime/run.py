"""The closed loop: plant -> observer -> deadband -> admittance -> reference -> controller.

One control tick (paper Fig. 3, DESIGN.md sec. 1):

    r      = plant.read()                         q, dq, tau_m (sensors only)
    F_e    = observer.update(r)                   eq. 16-21, deadbanded (sec. 4.3)
    dx_e   = admittance.step(F_e)                 eq. 4
    dx_d   = dx_user + dx_e,  x_d = x_d0 + ...    eq. 5
    dx_r   = dx_d + K_x (x_d - x)  (+ orientation hold)   eq. 3
    u      = controller.step(q, dx_r, F_e)        eq. 2 or the QP
    plant.command(u); plant.step()

Modes (task ``mode``): ``closed_loop`` as above; ``kinematic`` integrates q with the
command on the controller's model (no plant, no forces: the FEAE reconfiguration of
sec. 4.2); ``hold`` runs the plant and the observer with a zero command (the arm holds
its position: the force-estimation experiment of sec. 4.3).

Faults (issue 8). Every reading goes through :class:`~wmm_qp.faults.SensorGuard` first;
a ``[faults]`` table wraps the plant and the QP backend (:mod:`wmm_qp.faults`). What the
loop does, and whether the run goes on:

- reading refused (NaN/inf, stale, implausible torque): the tick sends the zero command
  (the arm servo holds its position, the base stops) and skips the observer, the
  admittance and the controller, so no NaN and no stale state reaches them. The run
  goes on.
- implausible force estimate (norm beyond 400 N, e.g. near a singularity of the arm, and for
  0.5 s after one): the admittance gets zero force, the controller still runs (holding
  the handle's pose). The observer raising (its force map is singular at an exactly
  stretched arm) is handled the same way. The run goes on.
- the controller raises (anything, e.g. a solver exception nobody planned for): the
  zero command for that tick, status ``fallback``; the run goes on.
- the QP solver fails or the QP is infeasible: the controller's own fallback (its
  safe command, see :mod:`wmm_qp.control.controllers.status`); the run goes on.
- a non-finite command: replaced by zero (``nan_command``); the run goes on.
- anything else that escapes the tick (a bug, the plant failing): the run stops; the
  recording is closed with what ran and marked interrupted, and the exception is raised.

On every tick that holds still (any of the above), the desired pose is frozen too: the
admittance state is rolled back and the reference time only advances on good ticks, so
when the loop comes back it resumes where it stopped, without a catch-up jump.

Zero velocity is inside every bound by construction (position bounds allow 0 at or past
a limit, torque rows are softened to "no worse than now"), so every fallback above is a
bounded command. Each event is logged per tick (``fault_injected``, ``fault_handled``,
``bound_excess``) and counted in the metrics.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wmm_qp.control.admittance import AdmittanceFilter
from wmm_qp.errors import PlantDivergedError
from wmm_qp.records.metrics import compute_metrics
from wmm_qp.records.runlog import RunLog, status_code
from wmm_qp.robot import RobotModel
from wmm_qp.runtime.guard import (
    CONTROLLER_RAISED,
    FORCE_IMPLAUSIBLE,
    OBSERVER_RAISED,
    SensorGuard,
)
from wmm_qp.task import Task

FLUSH_PERIOD_S = 0.25  # simulated time between recording batches (crash safety)


@dataclass
class RunResult:
    log: RunLog
    metrics: dict[str, Any]
    rrd_path: Path | None = None
    interrupted: bool = False
    extra: dict[str, Any] = field(default_factory=dict)


class _StopRequest:
    """Ctrl-C (SIGINT) and SIGTERM during a run set a flag that the loop reads between
    ticks: a signal never interrupts a tick, a solver or the recorder half-way (an
    exception raised inside rerun's writer could leave it unable to close the file)."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def _handler(self, signum, frame) -> None:  # noqa: ARG002
        self.signum = signum

    @contextmanager
    def installed(self):
        try:
            previous = {s: signal.signal(s, self._handler) for s in (signal.SIGINT, signal.SIGTERM)}
        except ValueError:  # not the main thread: leave signals alone
            yield self
            return
        try:
            yield self
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)


@contextmanager
def _signals_deferred():
    """Ignore SIGINT and SIGTERM for the duration (main thread only)."""
    try:
        previous = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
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
        "solver": task.controller.solver if task.mode != "hold" else None,
        "observer": observer_kind,
        "control_dt_s": task.control_dt_s,
        "duration_s": task.duration_s,
        "tau_lim_nm": robot.params.tau_lim_nm.tolist(),
        "w_tau": robot.params.w_tau.tolist(),
        "q_lower": _limits_json(robot.q_lower),
        "q_upper": _limits_json(robot.q_upper),
        "K_d": list(task.admittance.K_d) if task.admittance.enabled else None,
        "feae": {"enabled": task.feae.enabled, "delta": list(task.feae.delta)},
        "forces": [
            {
                "start_s": s.start_s,
                "end_s": s.end_s,
                "ramp_s": s.ramp_s,
                "kind": s.kind,
                "shape": s.shape,
                "force_world_n": list(s.force_world_n),
            }
            for s in task.forces.segments
        ],
        "faults": task.faults.as_table() if task.faults.any else None,
        "interrupted": False,
    }


class _Pipeline:
    """The per-run objects, built once; ``tick`` is the control step."""

    def __init__(self, task: Task, robot_true: RobotModel) -> None:
        from wmm_qp.control.controllers import make_controller
        from wmm_qp.control.feae import Feae
        from wmm_qp.control.reference import EndEffectorReference
        from wmm_qp.estimation import make_observer
        from wmm_qp.robot.friction import FrictionParams
        from wmm_qp.sim import make_plant
        from wmm_qp.sim.realism import perturbed_friction, perturbed_robot

        self.task = task
        dt = task.control_dt_s
        self.robot_true = robot_true
        # The controller and the observer only ever see this (possibly wrong) model.
        self.robot = (
            perturbed_robot(robot_true, task.realism) if task.mode != "kinematic" else robot_true
        )
        self.plant = None
        self.observer = None
        self.controller = None
        if task.mode in ("closed_loop", "hold"):
            self.plant = make_plant(task, robot=robot_true)
            friction_true = FrictionParams.from_config(task.plant) if task.plant.friction else None
            friction_est = (
                perturbed_friction(friction_true, task.realism)
                if friction_true is not None
                else None
            )
            self.observer = make_observer(task.observer, self.robot, dt, friction_est)
        if task.mode in ("closed_loop", "kinematic"):
            self.controller = make_controller(task.controller, task.feae, self.robot, dt)
        self.feae = Feae(self.robot, task.feae)
        self.admittance = AdmittanceFilter(task.admittance, dt)
        self.reference = EndEffectorReference(
            self.robot, task.controller.K_x, task.controller.K_rot
        )
        self.q = np.asarray(task.q0, dtype=float).copy()  # kinematic mode's state
        self.x_d0, _ = self.robot.fk(self.q)
        self.reference.reset(self.q)
        self.dx_user = np.asarray(task.admittance.user_velocity_m_s, dtype=float)
        self.u_zero = np.zeros(robot_true.n_wheels + robot_true.n_arm)
        self.f_zero = np.zeros(3)
        self.guard = SensorGuard(robot_true.params.tau_lim_nm)
        self.good_ticks = 0  # ticks with an accepted reading: the reference's clock
        self.x_d = self.x_d0.copy()
        self.f_est_last = np.zeros(3)
        self._f_nan = np.full(3, np.nan)
        self._dq_zero = np.zeros(robot_true.nq)
        self._adm_state = np.zeros((2, 3))  # admittance (x_e, dx_e) before this tick's step
        self.injector = None
        if task.faults.any:
            self._install_faults()

    def _install_faults(self) -> None:
        from wmm_qp.faults import FaultInjector, FaultyBackend, FaultyPlant

        self.injector = FaultInjector(self.task.faults)
        if self.plant is not None and self.task.faults.sensor_faults:
            self.plant = FaultyPlant(self.plant, self.injector)
        backend = getattr(self.controller, "backend", None)  # pinv has none
        if backend is not None and self.task.faults.solver_faults:
            self.controller.backend = FaultyBackend(backend, self.injector)

    def _bound_excess(self, dq: np.ndarray) -> float:
        """How far dq breaks the controller's bounds of this tick (0 inside them): the
        largest of lb - dq, dq - ub (rad/s, m/s) and G dq - h (rad/s on the wheel rows, Nm
        on the torque rows; h softened where q already violates a torque bound)."""
        b = getattr(self.controller, "last_bounds", None)
        if b is None:
            return np.nan
        # dq is finite here, so an infinite bound gives -inf, never NaN
        worst = max(float((b.lb - dq).max()), float((dq - b.ub).max()), 0.0)
        if b.G.shape[0]:
            worst = max(worst, float((b.G @ dq - b.h).max()))
        return worst

    def _hold_command(self) -> tuple[np.ndarray, float]:
        """The command of a tick without a trusted reading or controller output: the
        controller's braking command (rest where the acceleration bounds allow it, a
        deceleration inside them while moving), zero if even that fails; and its excess
        over the last bounds."""
        try:
            out = self.controller.brake()
        except Exception:  # noqa: BLE001 - a controller that cannot brake: zero
            return self.u_zero, self._bound_excess(self._dq_zero)
        if not np.all(np.isfinite(out.u)):
            return self.u_zero, self._bound_excess(self._dq_zero)
        return out.u, self._bound_excess(out.dq)

    def tick(self, i: int, log: RunLog) -> None:
        task, dt = self.task, self.task.control_dt_s
        d = log.data
        t = i * dt
        t0 = time.perf_counter()
        injected = 0
        if self.injector is not None:
            self.injector.now(t)
            injected = self.injector.mask(t)
        refused = handled = 0
        f_est, f_adm = None, self.f_zero
        if self.plant is not None:
            r = self.plant.read()
            q_meas = r.q
            refused = handled = self.guard.check(r)
            if not refused:
                try:
                    est = self.observer.update(r)
                except Exception:  # noqa: BLE001 - e.g. a singular force map: no estimate
                    est = None
                if est is None:
                    self.guard.check_estimate(self._f_nan, t)  # starts the hold-off
                    f_est, f_adm = self.f_est_last, self.f_zero
                    handled = FORCE_IMPLAUSIBLE | OBSERVER_RAISED
                else:
                    f_est, f_adm = est.f_world_n, est.f_deadbanded_n
                    self.f_est_last = f_est
                    if self.guard.check_estimate(f_est, t):
                        handled, f_adm = FORCE_IMPLAUSIBLE, self.f_zero
            else:
                f_est = self.f_est_last  # the log shows the estimate as it was held
        else:
            q_meas = self.q
        if not task.admittance.enabled or self.controller is None:
            f_adm = self.f_zero  # hold mode: nothing follows the admittance
        status, n_active, solve_us, h, excess = "ok", 0, np.nan, np.nan, np.nan
        nan_cmd = False
        u = self.u_zero
        dx_r = np.zeros(6)
        if refused:  # refused reading: brake to rest, freeze the reference (module docstring)
            x_d = self.x_d
            if self.controller is not None:
                status = "fallback"
                u, excess = self._hold_command()
        else:
            adm = self.admittance
            self._adm_state[0] = adm.x_e_m
            self._adm_state[1] = adm.dx_e_m_s
            x_e, dx_e = adm.step(f_adm)
            x_d = self.x_d0 + self.dx_user * (self.good_ticks * dt) + x_e
            if self.controller is not None:
                dx_d = self.dx_user + dx_e
                dx_r = self.reference.twist(q_meas, x_d, dx_d)
                try:
                    # the torque bounds need the load the arm carries, deadband or not (the
                    # deadband is the admittance's, sec. 4.3): the raw estimate unless refused
                    raw_ok = f_est is not None and not handled & FORCE_IMPLAUSIBLE
                    f_ctrl = f_est if raw_ok else f_adm
                    out = self.controller.step(q_meas, dx_r, f_ctrl)
                except Exception:  # noqa: BLE001 - any controller failure: brake to rest
                    out = None
                    handled, status = handled | CONTROLLER_RAISED, "fallback"
                    u, excess = self._hold_command()
                if out is not None:
                    u = out.u
                    if not np.isfinite(u).all():  # never send NaN: hold still instead
                        u, nan_cmd = self.u_zero, True
                        excess = 0.0
                    else:
                        excess = self._bound_excess(out.dq)
                    status, solve_us = out.status, out.solve_time_s * 1e6
                    active = out.active_bounds
                    n_active = active if isinstance(active, int) else len(active)
                    h = out.feae_h
            if status == "fallback" or nan_cmd:
                # the robot holds still this tick: so does the desired motion (no catch-up
                # jump when the controller is back)
                adm.x_e_m[:] = self._adm_state[0]
                adm.dx_e_m_s[:] = self._adm_state[1]
                x_d = self.x_d
            else:
                self.x_d = x_d.copy()
                self.good_ticks += 1
        if self.plant is not None:
            self.plant.command(u)
        tick_us = (time.perf_counter() - t0) * 1e6

        # ---- log (before the plant moves: the row is the state the tick saw) ----------
        d["t_s"][i] = t
        d["q_meas"][i] = q_meas
        d["x_d_m"][i] = x_d
        d["dx_r"][i] = dx_r
        d["u_cmd"][i] = u
        d["status"][i] = status_code(status)
        d["active_bounds"][i] = n_active
        d["solve_time_us"][i] = solve_us
        d["tick_time_us"][i] = tick_us
        d["nan_command"][i] = nan_cmd
        d["fault_injected"][i] = injected
        d["fault_handled"][i] = handled
        d["bound_excess"][i] = excess
        if self.plant is not None:
            tr = self.plant.truth()
            q_true = tr.q
            d["dq"][i] = tr.dq
            d["tau_m_nm"][i] = r.tau_m_nm
            d["tau_applied_nm"][i] = tr.tau_applied_nm
            d["saturated"][i] = tr.saturated
            d["f_true_world_n"][i] = tr.f_ext_world_n
            d["f_payload_world_n"][i] = tr.f_payload_world_n
            d["f_est_world_n"][i] = f_est
            d["f_adm_world_n"][i] = f_adm
        else:
            q_true = self.q
        d["q"][i] = q_true
        d["x_ee_m"][i] = self.robot_true.fk(q_true)[0]
        if not np.isfinite(h):  # the controller did not evaluate FEAE: the log still shows it
            h = self.feae.value(q_true)
        d["feae_h"][i] = h
        # gravity-related ||W_tau g|| on FEAE's own model (Fig. 6b), not the loaded torque
        d["tau_w_norm"][i] = self.feae.gravity_torque_norm(q_true)
        log.commit()

        # ---- advance ------------------------------------------------------------------
        if self.plant is not None:
            self.plant.step()
        else:
            dq = self.robot.wheel_to_joint_velocity(u, self.q)
            self.q = self.q + dq * dt
            d["dq"][i] = dq


def run_task(
    task: Task,
    *,
    rrd_path: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    robot: RobotModel | None = None,
) -> RunResult:
    """Run a task to the end (or to Ctrl-C / SIGTERM), recording if ``rrd_path`` is set.

    Interruption is not an error: the log and the recording hold what ran, and the
    metrics say ``interrupted: true``. Neither is a simulated robot that goes unstable
    (``PlantDivergedError``, e.g. pinv driving the stretched arm): the run stops at that
    tick and the metrics give its time, ``plant_diverged_s``. Any other exception out of
    the loop stops the run the same way (the recording is closed, marked interrupted,
    with the error in its meta), then propagates. Nothing is written before the pipeline
    is built, so a bad task (unknown solver, ...) leaves no file behind.
    """
    robot = robot or RobotModel(task.robot_file)
    pipe = _Pipeline(task, robot)
    observer_kind = task.observer.kind if pipe.observer is not None else None
    log = RunLog(capacity=task.n_ticks, meta=run_meta(task, robot, observer_kind))
    recorder = None
    flush_every = max(1, int(round(FLUSH_PERIOD_S / task.control_dt_s)))
    flushed = 0
    interrupted = False
    failure: Exception | None = None
    try:
        with _StopRequest().installed() as stop:
            if rrd_path is not None:
                from wmm_qp.records.recording import Recorder

                rrd_path = Path(rrd_path)
                rrd_path.parent.mkdir(parents=True, exist_ok=True)
                recorder = Recorder(rrd_path, robot, log.meta)
            for i in range(task.n_ticks):
                if stop.signum is not None:
                    interrupted = True
                    break
                try:
                    pipe.tick(i, log)
                except PlantDivergedError as exc:  # the row of that tick is logged; stop there
                    log.meta["plant_diverged_s"] = exc.t_s
                    break
                if recorder is not None and log.n - flushed >= flush_every:
                    recorder.append(log, flushed, log.n)
                    flushed = log.n
                if progress is not None:
                    progress(i + 1, task.n_ticks)
    except KeyboardInterrupt:  # outside the main thread's handler (e.g. in a worker)
        interrupted = True
    except Exception as exc:  # noqa: BLE001 - closed like an interruption, then re-raised
        interrupted, failure = True, exc
        log.meta["error"] = f"{type(exc).__name__}: {exc}"
    log.meta["interrupted"] = interrupted
    with _signals_deferred():  # a second Ctrl-C must not cut the closing of the file
        metrics = compute_metrics(log)
        if recorder is not None:
            if log.n > flushed:
                recorder.append(log, flushed, log.n)
            recorder.close(metrics, interrupted=interrupted)
    if failure is not None:
        raise failure
    return RunResult(log=log, metrics=metrics, rrd_path=rrd_path, interrupted=interrupted)
