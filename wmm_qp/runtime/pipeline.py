"""The control tick, in steps (paper Fig. 3):

    sense      r = plant.read(), checked by the guard         q, dq, tau_m (sensors only)
    estimate   F_e = observer.update(r)                         eq. 16-21, deadbanded (sec. 4.3)
    reference  admittance state' = next(state, F_e)            eq. 4
               x_d = x_d0 + dx_user t + x_e, dx_r = dx_d + K_x (x_d - x)   eq. 5, 3
    control    u = controller.step(q, dx_r, F_e)                eq. 2 or the stack
    commit     the admittance and the reference advance only on a tick that moved; where
               the bounds held the end effector back (primary_stuck), the admittance
               state advances by the motion achieved, not the one asked (no wind-up)
    command    plant.command(u); the tick is logged (a simulator's truth with it, then
               its step: :mod:`wmm_qp.runtime.simulation`)

What the tick does when something goes wrong, all decided in :meth:`Pipeline._control`:

| event                                            | command                 | reference |
|--------------------------------------------------|-------------------------|-----------|
| reading refused (non-finite, stale, implausible) | braking command         | frozen    |
| observer raised / estimate implausible (0.5 s)   | the controller's (*)    | runs      |
| estimate check tripped (until released)          | braking command         | frozen    |
| handle watchdog tripped (until the user lets go)  | the hold's command (**) | frozen    |
| controller raised                                | braking command         | frozen    |
| controller's own fallback (QP failed)            | its safe command        | frozen    |
| non-finite command                               | braking command         | frozen    |

(*) with zero force into the admittance: the handle holds its pose.
(**) status ``watchdog_hold``: the handle stopped, the joints brought to rest
(:mod:`wmm_qp.runtime.handle_hold`; pinv: the braking command); released, the admittance
takes up from where the handle is (:mod:`wmm_qp.runtime.handle_watchdog`).

"Frozen": the admittance state and the reference's clock keep their values, so when the
robot moves again the desired motion resumes where it stopped, without a catch-up jump.
The braking command is zero where the bounds allow it, else a deceleration inside them
(:meth:`wmm_qp.control.controller.Controller.brake`); a simulated robot that diverges
(``PlantDivergedError``) stops the run (:mod:`wmm_qp.runtime.run`). Modes: ``closed_loop``
(MuJoCo plant, observer, controller), ``kinematic`` (the controller on the kinematic
plant: no forces, no observer), ``hold`` (MuJoCo plant and observer, zero command).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from wmm_qp.control.admittance import AdmittanceFilter, AdmittanceState
from wmm_qp.control.objectives.end_effector_velocity import EndEffectorVelocity
from wmm_qp.control.support import SupportMode
from wmm_qp.records.runlog import RunLog
from wmm_qp.robot import RobotModel
from wmm_qp.robot.interface import SensorReading
from wmm_qp.runtime.estimate_check import EstimateCheck
from wmm_qp.runtime.guard import (
    CONTROLLER_RAISED,
    ESTIMATE_HELD,
    FORCE_IMPLAUSIBLE,
    OBSERVER_RAISED,
    SensorGuard,
)
from wmm_qp.runtime.handle_hold import HandleHold
from wmm_qp.runtime.handle_watchdog import HandleWatchdog, watchdog_acts
from wmm_qp.runtime.ready_move import ReadyPhase
from wmm_qp.status import (
    FALLBACK,
    OK,
    PRIMARY_STUCK,
    SAFETY_STOP,
    WATCHDOG_HOLD,
    status_code,
)

if TYPE_CHECKING:
    from wmm_qp.task import Task


@dataclass
class Estimate:
    """The force this tick: the raw estimate (logged, and what the controller's torque
    bounds carry), what the admittance gets, the guard's reaction bits, the fit's
    residual (fraction of tau_lim) and whether the estimate check holds the robot."""

    f_est: np.ndarray | None
    f_adm: np.ndarray
    handled: int = 0
    residual: float = math.nan
    held: bool = False

    @property
    def f_raw(self) -> np.ndarray | None:
        """The raw estimate unless it was withheld (none, or implausible): what the torque
        bounds carry and the support mode watches, deadband or not."""
        if self.f_est is None or self.handled & FORCE_IMPLAUSIBLE:
            return None
        return self.f_est


@dataclass
class ControlStep:
    """What the tick decided: the command and what to log; ``hold``: the robot holds
    still this tick (the reference freezes); ``adm_next``: the admittance's next state."""

    u: np.ndarray
    status: str
    x_d: np.ndarray
    dx_r: np.ndarray
    hold: bool
    adm_next: AdmittanceState | None = None
    n_active: int = 0
    solve_us: float = math.nan
    feae_h: float = math.nan
    excess: float = math.nan
    nan_command: bool = False
    handled: int = 0


def reference_objective(controller, robot) -> EndEffectorVelocity:
    """The objective whose gains form the run's eq. 3: the end-effector objective of the
    controller's stack, else (a stack without one, or no controller) one with the
    default gains."""
    stack = getattr(controller, "stack", None)
    for objective in stack.reference_followers if stack is not None else ():
        if isinstance(objective, EndEffectorVelocity):
            return objective
    return EndEffectorVelocity(robot)


class Pipeline:
    """One run's objects, built once, and the control tick (:meth:`tick`). ``plant``,
    ``backend``: use these instead of the ones the task describes; ``plant`` is any
    :class:`~wmm_qp.robot.interface.RobotDriver` (a real robot's driver: the loop only
    reads and commands it) or a simulator, which :class:`~wmm_qp.runtime.simulation.
    Simulation` steps between the ticks."""

    def __init__(self, task: Task, robot_true: RobotModel, *, plant=None, backend=None) -> None:
        from wmm_qp.runtime.build import build_parts

        self.task = task
        self.dt = task.control_dt_s
        self.robot_true = robot_true
        parts = build_parts(task, robot_true, plant=plant, backend=backend)
        self.robot, self.plant, self.observer = parts.robot, parts.plant, parts.observer
        self.controller, self.injector = parts.controller, parts.injector
        self.admittance = AdmittanceFilter(task.admittance, self.dt)
        self.support = (
            SupportMode(task.support, task.admittance, self.dt, self.robot.params.tau_lim_nm)
            if task.support.enabled and task.admittance.enabled and self.controller is not None
            else None
        )
        self.reference = reference_objective(self.controller, self.robot)
        q0 = np.asarray(task.q0, dtype=float)
        self.x_d0, self.R_d0 = self.robot.fk(q0)
        self.dx_user = np.asarray(task.admittance.user_velocity_m_s, dtype=float)
        self.follows = task.admittance.enabled and self.controller is not None
        self.guard = SensorGuard(robot_true.params.tau_lim_nm)
        self.estimate_check = (
            EstimateCheck(task.observer, self.dt) if self.observer is not None else None
        )
        self.watchdog = (
            HandleWatchdog(task.watchdog, task.admittance, self.dt, acts=watchdog_acts(task))
            if self.follows and self.observer is not None
            else None
        )  # fmt: skip
        self.u_zero = np.zeros(robot_true.n_wheels + robot_true.n_arm)
        self.f_zero = np.zeros(3)
        self._f_nan = np.full(3, np.nan)
        self.adm_state = AdmittanceState.rest()
        self.x_d = self.x_d0.copy()
        self.good_ticks = 0  # ticks that moved: the reference's clock
        self.f_est_last = np.zeros(3)
        # the estimate check's stops of this run, as the metrics give them (safety_stops):
        # the tick's figures when it tripped, the time it released
        self.safety_stops: list[dict] = []
        self._stop_pending: dict | None = None  # tripped this tick: its time comes at the log
        # a blind start (the straight arm): the arm bends out before anyone is followed
        self.ready = ReadyPhase.for_run(self.controller, q0, self.dt) if self.follows else None
        self.handle_hold = (
            HandleHold.for_run(self.controller, self.dt) if self.watchdog is not None else None
        )

    # ---- the tick --------------------------------------------------------------------
    def tick(self, i: int, log: RunLog, truth: Callable[[int, dict], None] | None = None) -> None:
        """Control tick ``i``: read, control, command, and the row logged. ``truth(i,
        data)`` writes the row's ground truth before it is committed (a simulated robot's,
        :class:`wmm_qp.runtime.simulation.Simulation`, which then steps the physics)."""
        t0 = time.perf_counter()
        r, est, step, injected = self.control_tick(i)
        tick_us = (time.perf_counter() - t0) * 1e6
        self._log(log, i, r, est, step, injected, tick_us)
        if truth is not None:
            truth(i, log.data)
        log.commit()
        if self._stop_pending is not None:  # the stop's time: the row's, the plant's clock
            self._stop_pending["t_s"] = float(log.data["t_s"][i])
            self.safety_stops.append(self._stop_pending)
            log.meta["safety_stops"] = self.safety_stops
            self._stop_pending = None
        elif self.safety_stops and not est.held and self.safety_stops[-1]["released_s"] is None:
            self.safety_stops[-1]["released_s"] = float(log.data["t_s"][i])

    def control_tick(self, i: int) -> tuple[SensorReading, Estimate, ControlStep, int]:
        """Everything of tick ``i`` up to the command sent (what ``tick_time_us`` times):
        sense, estimate, control, commit, command. Returns what the log needs."""
        t = i * self.dt
        injected = 0
        if self.injector is not None:
            self.injector.now(t)
            injected = self.injector.mask(t)
        r = self.plant.read()
        refused = self.guard.check(r)
        if refused:
            held = self.estimate_check is not None and self.estimate_check.held and self.follows
            est = Estimate(self.f_est_last, self.f_zero, refused, held=held)
        else:
            est = self._estimate(r, t)
            if self.watchdog is not None and self.ready is None:
                self._watch(r.q, est)
        if self.ready is not None and not refused and not est.held:
            step = self._ready_step(r.q, est, r.tau_m_nm)
        else:
            step = self._control(r.q, refused, est, r.tau_m_nm)
        self._commit(step)
        if self.watchdog is not None and not step.hold:
            self.watchdog.advance(est.f_adm)
        self.plant.command(step.u)
        return r, est, step, injected

    def _ready_step(self, q: np.ndarray, est: Estimate, tau_m_nm) -> ControlStep:
        """A tick of the start's reconfiguration (the reference frozen: a hold); on its
        last, the admittance, the watchdog and the support mode start from the pose it
        reached, and the run's controller from its last command."""
        x, _ = self.robot.fk(q)
        step, out = self._phase_step(self.ready.command, q, est, tau_m_nm, x)
        if out is not None and self.ready.done:
            self.controller.reset(self.ready.controller.dq_prev)
            self.x_d0, self.R_d0 = self.robot.fk(q + out.dq * self.dt)
            self.adm_state = AdmittanceState.rest()
            self.x_d = self.x_d0.copy()
            if self.watchdog is not None:
                self.watchdog.rebase(self.adm_state)
            if self.support is not None:
                self.support.reanchor(self.adm_state)
            self.ready = None
        return step

    def _watch(self, q: np.ndarray, est: Estimate) -> None:
        """The handle watchdog's check of this reading; where it releases (the user let
        go), the admittance takes up from where the handle is, at rest, and the
        watchdog and the support mode's spring start from there."""
        x, _ = self.robot.fk(q)
        nominal = self.x_d0 + self.dx_user * (self.good_ticks * self.dt)
        f = None if est.handled & FORCE_IMPLAUSIBLE else est.f_adm
        if self.watchdog.check(float(x[2]), float(nominal[2]), f):
            self.adm_state = AdmittanceState(x - nominal, np.zeros(3))
            self.x_d = x
            self.watchdog.rebase(self.adm_state)
            if self.support is not None:
                self.support.reanchor(self.adm_state)

    def _estimate(self, r: SensorReading, t: float) -> Estimate:
        """The observer's estimate of an accepted reading, checked for plausibility."""
        if self.observer is None:
            return Estimate(None, self.f_zero)
        try:
            est = self.observer.update(r)
        except Exception:  # noqa: BLE001 - e.g. a singular force map: no estimate
            est = None
        if est is None:
            self.guard.check_estimate(self._f_nan, t)  # starts the hold-off
            return Estimate(self.f_est_last, self.f_zero, FORCE_IMPLAUSIBLE | OBSERVER_RAISED)
        self.f_est_last = est.f_world_n
        was_held = self.estimate_check.held
        bits = self.estimate_check.check(t, est.f_world_n, est.residual)
        held = self.estimate_check.held and self.follows
        if held and not was_held:
            self._stop_pending = self._safety_stop(bits, r, est)
        if self.guard.check_estimate(est.f_world_n, t):
            return Estimate(est.f_world_n, self.f_zero, FORCE_IMPLAUSIBLE, est.residual, held)
        f_adm = est.f_deadbanded_n if self.follows else self.f_zero
        return Estimate(est.f_world_n, f_adm, 0, est.residual, held)

    def _safety_stop(self, bits: int, r: SensorReading, est) -> dict:
        """The stop the estimate check just made: what tripped, with its figures (the
        per-joint residual |tau_d - J_m^T f_e| / tau_lim, from the observer's model)."""
        J_m = self.robot.jacobian(r.q)[:3, self.robot.nq - self.robot.n_arm :]
        ratio = np.abs(est.tau_d_nm - J_m.T @ est.f_world_n) / self.robot.params.tau_lim_nm
        figures = self.estimate_check.trip_figures(bits, est.f_world_n, ratio)
        return {
            "t_s": math.nan,
            "cause": "estimate check: " + ", ".join(f["test"] for f in figures),
            "figures": figures,
            "f_est_world_n": [float(v) for v in est.f_world_n],
            "tau_d_nm": [float(v) for v in est.tau_d_nm],
            "released_s": None,
        }

    def _control(self, q: np.ndarray, refused: int, est: Estimate, tau_m_nm=None) -> ControlStep:
        """The command, and every fault's reaction (the module's table)."""
        if refused:
            return self._hold(OK if self.controller is None else FALLBACK, np.zeros(6))
        if est.held:  # the estimate check: the robot does not follow this estimate
            # nor brake on the torque readings it doubts: a biased sensor read as a joint
            # past its limit made the brake keep the previous command for the whole stop
            return self._hold(SAFETY_STOP, np.zeros(6), ESTIMATE_HELD, (q, None, None))
        if (held := self._watchdog_hold(q, est, tau_m_nm)) is not None:
            return held
        adm_next = self._admittance_next(est, tau_m_nm)
        x_d = self._desired(adm_next)
        if self.controller is None:  # hold mode: the servo holds, nothing follows
            return ControlStep(self.u_zero, OK, x_d, np.zeros(6), False, adm_next)
        self.reference.set_target(x_d, self.R_d0, self.dx_user + adm_next.dx_e_m_s)
        dx_r = self.reference.twist_at(*self.robot.fk(q))
        try:
            # the torque bounds need the load the arm carries, deadband or not (the
            # deadband is the admittance's, sec. 4.3)
            f = est.f_raw if est.f_raw is not None else est.f_adm
            out = self.controller.step(q, dx_r, f, tau_m_nm)
        except Exception:  # noqa: BLE001 - any controller failure: brake
            return self._hold(FALLBACK, dx_r, CONTROLLER_RAISED)
        # never send NaN: hold still instead (one sum: NaN or inf anywhere makes it
        # non-finite, as does an overflowing one, |u| ~ 1e308: the safe side)
        finite = math.isfinite(out.u.sum())
        if not finite:  # the braking command of the last state instead: no jump to zero
            held = self._hold(FALLBACK, dx_r)
            return dataclasses.replace(held, nan_command=True)
        hold = out.status == FALLBACK
        if out.status == PRIMARY_STUCK:
            adm_next = self._achieved(adm_next, out.dq, dx_r, out.primary_forced_error)
            x_d = self._desired(adm_next)
        return ControlStep(
            out.u,
            out.status,
            self.x_d if hold else x_d,
            dx_r,
            hold,
            adm_next,
            n_active=len(out.active_bounds),
            solve_us=out.solve_time_s * 1e6,
            feae_h=out.feae_h,
            excess=out.bound_excess,
        )

    def _watchdog_hold(self, q: np.ndarray, est: Estimate, tau_m_nm) -> ControlStep | None:
        """A tick of the watchdog's hold: the handle stopped while the joints come to
        rest (:mod:`wmm_qp.runtime.handle_hold`; pinv brakes). None where the watchdog
        does not hold (a hold that just ended hands its last command back)."""
        hold = self.handle_hold
        if self.watchdog is None or not self.watchdog.held:
            if hold is not None and hold.active:
                hold.hand_back(self.controller)
            return None
        if hold is None:
            return self._hold(WATCHDOG_HOLD, np.zeros(6), 0, (q, est.f_est, tau_m_nm))
        if not hold.active:
            hold.start(self.controller)
        if self.support is not None:  # its release counts down while the watchdog holds
            self.support.observe(est.f_raw, self.adm_state, tau_m_nm)
        return self._phase_step(hold.command, q, est, tau_m_nm, self.x_d, WATCHDOG_HOLD)[0]

    def _phase_step(self, command, q, est: Estimate, tau_m_nm, x_d, status=None):
        """(the held tick of a phase with a controller of its own, its output) with
        ``command(q, f, tau_m)`` (the start's reconfiguration, the watchdog's hold),
        ``status`` its status (None: the output's); where it raises or gives a non-finite
        command, the braking command instead and output None."""
        f = est.f_est if est.f_est is not None else self.f_zero
        try:
            out = command(q, f, tau_m_nm)
        except Exception:  # noqa: BLE001 - as any controller failure: brake
            return self._hold(FALLBACK, np.zeros(6), CONTROLLER_RAISED), None
        if not math.isfinite(out.u.sum()):
            return dataclasses.replace(self._hold(FALLBACK, np.zeros(6)), nan_command=True), None
        step = ControlStep(out.u, status or out.status, x_d, np.zeros(6), True,
                           n_active=len(out.active_bounds), solve_us=out.solve_time_s * 1e6,
                           excess=out.bound_excess)  # fmt: skip
        return step, out

    def _admittance_next(self, est: Estimate, tau_m_nm) -> AdmittanceState:
        """The admittance's next state: the support mode's (which watches the raw
        estimate and the measured torques) where the task has one, else the compliant
        filter's."""
        if self.support is None:
            return self.admittance.next(self.adm_state, est.f_adm)
        self.support.observe(est.f_raw, self.adm_state, tau_m_nm)
        return self.support.next(self.adm_state, est.f_adm)

    def _desired(self, adm: AdmittanceState) -> np.ndarray:
        """x_d of eq. 5 for this admittance state (the reference's clock: ticks moved)."""
        return self.x_d0 + self.dx_user * (self.good_ticks * self.dt) + adm.x_e_m

    def _achieved(
        self, adm_next: AdmittanceState, dq: np.ndarray, dx_r: np.ndarray, forced: np.ndarray | None
    ) -> AdmittanceState:
        """The admittance state advanced by the linear motion the command achieves rather
        than the one asked: dx_e loses the shortfall (J dq - dx_r)_lin, x_e integrates
        what is left (back-calculation). A bound that holds the handle back then leaves
        no offset to catch up on once it lets go, and the handle stops when the push
        does. The shortfall is the bounds' only: ``forced``, where the controller gives
        it (wqp's weighted level misses the twist by its trade as well, which the
        reference's K_x corrects; taken into x_e, that would be integrated into a drift
        of the handle)."""
        if forced is not None:
            shortfall = forced[:3]
        else:
            shortfall = self.controller.configuration.J[:3] @ dq - dx_r[:3]
        dx_e = adm_next.dx_e_m_s + shortfall
        return AdmittanceState(self.adm_state.x_e_m + self.dt * dx_e, dx_e)

    def _hold(self, status: str, dx_r: np.ndarray, handled: int = 0, reading=None) -> ControlStep:
        """A tick that holds still: the controller's braking command (zero if it has
        none or it fails), the reference frozen. ``reading``: (q, f, tau_m) of a trusted
        reading, at which the brake is computed (else at the controller's last state)."""
        u, excess = self.u_zero, math.nan
        # during the start's reconfiguration or the watchdog's hold, their own controller
        # knows the last command
        ctrl = self.controller
        if self.ready is not None:
            ctrl = self.ready.controller
        elif self.handle_hold is not None and self.handle_hold.active:
            ctrl = self.handle_hold.controller
        if ctrl is not None:
            try:
                out = ctrl.brake(*(reading or ()))
                if np.isfinite(out.u).all():
                    u, excess = out.u, out.bound_excess
            except Exception:  # noqa: BLE001 - a controller that cannot brake: zero
                pass
        return ControlStep(u, status, self.x_d, dx_r, True, excess=excess, handled=handled)

    def _commit(self, step: ControlStep) -> None:
        if step.hold:
            return
        self.adm_state = step.adm_next
        self.x_d = step.x_d
        self.good_ticks += 1

    # ---- the log: what the controller saw and did (a simulator adds its truth) ---------
    def _log(self, log: RunLog, i, r, est: Estimate, step: ControlStep, injected, tick_us):
        d = log.data
        d["t_s"][i] = i * self.dt  # the loop's clock; a simulator's truth gives its own
        d["q_meas"][i] = r.q
        d["x_d_m"][i] = step.x_d
        d["dx_r"][i] = step.dx_r
        d["u_cmd"][i] = step.u
        d["status"][i] = status_code(step.status)
        d["active_bounds"][i] = step.n_active
        d["solve_time_us"][i] = step.solve_us
        d["tick_time_us"][i] = tick_us
        d["nan_command"][i] = step.nan_command
        d["fault_injected"][i] = injected
        d["fault_handled"][i] = est.handled | step.handled
        d["bound_excess"][i] = step.excess
        if self.observer is not None:
            d["tau_m_nm"][i] = r.tau_m_nm
            d["f_est_world_n"][i] = est.f_est
            d["f_adm_world_n"][i] = est.f_adm
            d["residual"][i] = est.residual
            d["estimate_held"][i] = est.held
        d["feae_h"][i] = step.feae_h  # NaN where the controller did not evaluate FEAE
        d["support_mode"][i] = self.support is not None and self.support.on
        if self.watchdog is not None:
            d["handle_watchdog"][i] = self.watchdog.held
            d["handle_sink_m"][i] = self.watchdog.sink_m
