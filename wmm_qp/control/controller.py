"""The controller interface and what every redundancy-resolution controller shares: the
tick's configuration, the load-rate filter, the previous command, the output. What an
element keeps between ticks (FEAE's schedule) is the element's; the controller shows it
each command sent (``Stack.observe``) and resets it with the run.

    out = controller.step(q, dx_r, f_ext_world_n)   # one tick: ControlOutput
    out = controller.brake()                       # a tick without a trusted reading
    controller.reset()
"""

from __future__ import annotations

import abc
import math
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np

from wmm_qp.compiled import F8, V, kernel
from wmm_qp.control.config import ControllerConfig
from wmm_qp.control.configuration import Configuration, Kinematics
from wmm_qp.control.feae_config import FeaeConfig
from wmm_qp.control.objectives.feae import FeaeObjective
from wmm_qp.control.solve import StackSolution
from wmm_qp.control.stack import BoundSet, BuildContext, Stack
from wmm_qp.control.stack_spec import StackSpec, build_stack, stack_for
from wmm_qp.status import FALLBACK


@dataclass
class ControlOutput:
    """One tick's command and diagnostics.

    u: (11) wheel-space command [w_fl, w_fr, w_bl, w_br (rad/s), dq_1..dq_7 (rad/s)].
    dq: (10) the generalized velocity it realises [dx_b, dy_b (m/s), dtheta_b, dq_m].
    status: a name of :mod:`wmm_qp.status`. active_bounds: names of the bounds
    active at the solution (for pinv: the broken ones). feae_h: H (eq. 29) at q.
    primary_residual: the first level's ||A dq - b|| (the end effector's ||J dq - dx_r||).
    solve_time_s: the wall time of the whole ``step`` (state, bounds, every level's QP,
    FEAE), not the QP alone.
    primary_forced_error: the first objective's error A dq* - b that the bounds force (dq*
    the best within them for it alone) where its level weighs it against others (wqp),
    else None (the command's own error is the bounds': a lone first objective).
    bound_excess: how far dq breaks the bounds this tick imposed (0 inside; NaN when
    there were none, e.g. a non-finite input). bounds: those bounds (a BoundSet; None
    for a non-finite input).
    """

    u: np.ndarray
    dq: np.ndarray
    status: str
    active_bounds: tuple[str, ...] = ()
    solve_time_s: float = 0.0
    feae_h: float = math.nan
    qp_failed: bool = False
    primary_residual: float = 0.0
    bound_excess: float = math.nan
    bounds: BoundSet | None = None
    primary_forced_error: np.ndarray | None = None


class LoadRate:
    """df/dt of the external-force estimate (N/s, world) as a filtered derivative,

        r(s) = s / (tau s + 1) f(s);  backward Euler:
        r_k = (tau r_(k-1) + f_k - f_(k-1)) / (tau + dt)

    (tau = ``filter_s``): the observer's estimate is noisy, a raw difference over one
    tick is not a rate. The first call gives 0."""

    def __init__(self, filter_s: float, dt_s: float) -> None:
        if not (np.isfinite(filter_s) and filter_s > 0):
            raise ValueError(f"filter_s must be positive, got {filter_s!r}")
        self.filter_s, self.dt_s = float(filter_s), float(dt_s)
        self.rate_n_s = np.zeros(3)
        self._f_last: np.ndarray | None = None

    def reset(self) -> None:
        self.rate_n_s = np.zeros(3)
        self._f_last = None

    def update(self, f_world_n: np.ndarray) -> np.ndarray:
        if self._f_last is None:
            self._f_last = np.array(f_world_n, dtype=float)
            return self.rate_n_s
        self.rate_n_s = _rate_step(self.filter_s, self.dt_s, self.rate_n_s, f_world_n, self._f_last)
        return self.rate_n_s


@kernel((F8, F8, V, V, V))
def _rate_step(tau, dt, rate, f, f_last):  # pragma: no cover - compiled
    """LoadRate's backward-Euler step (a new array; f_last takes f)."""
    out = np.empty(3)
    for i in range(3):
        out[i] = (tau * rate[i] + (f[i] - f_last[i])) / (tau + dt)
        f_last[i] = f[i]
    return out


class Controller(abc.ABC):
    """u = step(q, dx_r, f_ext): one tick of redundancy resolution on a stack.

    Args:
        cfg: the [controller] options.
        feae: the [feae] options: what the stack's FEAE objectives measure (H, eq. 29)
            and climb (dq_N, eq. 30).
        robot: the controller's RobotModel (may differ from the plant's).
        dt_s: control period (s); position bounds are velocity bounds over it.
        stack: the stack to solve: a StackSpec (default: the default stack of
            ``cfg.kind``; an undeclared StackSpec: that one with its blocks) or a Stack
            built in Python (e.g. of mink's tasks and limits).
        obstacles: the surroundings (:class:`wmm_qp.robot.clearance.Obstacle`), for the
            collision constraint.
    """

    kind = ""

    def __init__(
        self,
        cfg: ControllerConfig,
        feae: FeaeConfig,
        robot,
        dt_s: float,
        stack: StackSpec | Stack | None = None,
        obstacles: tuple = (),
    ) -> None:
        if not (np.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be positive and finite, got {dt_s!r}")
        self.cfg, self.feae_cfg, self.robot, self.dt_s = cfg, feae, robot, float(dt_s)
        if isinstance(stack, Stack):  # built in Python (e.g. of mink tasks and limits)
            self.spec, self.stack = None, stack
        else:
            self.spec = stack_for(stack, cfg.kind)
            ctx = BuildContext(robot, self.dt_s, cfg, feae, tuple(obstacles))
            self.stack = build_stack(self.spec, ctx)
        feae_objectives = self.stack.find(FeaeObjective)
        #: the FEAE schedule whose H the output reports (the stack's first FEAE
        #: objective's; None: the stack has none, H is not evaluated)
        self.feae = feae_objectives[0].schedule if feae_objectives else None
        self.assembler = self.stack.assembler(robot)
        self.kinematics = Kinematics(robot)
        self.load_rate = (
            LoadRate(cfg.torque_load_rate_filter_s, self.dt_s) if self._needs_load_rate() else None
        )
        self.dq_prev = np.zeros(robot.nq)  # the previous command (rest at start)
        # the previous command's wheel speeds; None: derive them from dq_prev at this q
        self.wheel_speed_prev_rad_s: np.ndarray | None = np.zeros(robot.n_wheels)
        self.counts: Counter = Counter()  # status -> ticks
        self.configuration: Configuration | None = None  # the last tick's (for brake)
        self.dx_r_world = np.zeros(6)  # the last tick's reference twist

    def _needs_load_rate(self) -> bool:
        return self.stack.objectives_need_load_rate or self.stack.constraints_need_load_rate

    # ---- per tick ------------------------------------------------------------------
    def step(
        self,
        q: np.ndarray,
        dx_r: np.ndarray,
        f_ext_world_n: np.ndarray,
        tau_m_nm: np.ndarray | None = None,
    ) -> ControlOutput:
        """The command for this tick; always finite (statuses: wmm_qp.status).
        ``tau_m_nm``: the arm's measured joint torques (7, Nm), where the robot gives them
        (the acceleration-torque bound then starts from what the servo applies now)."""
        t0 = time.perf_counter()
        q = np.asarray(q, dtype=float)
        dx_r = np.asarray(dx_r, dtype=float)
        f = np.asarray(f_ext_world_n, dtype=float)
        # one sum for all three: NaN or inf anywhere makes it non-finite (as does a sum
        # that overflows, |x| ~ 1e308: no robot's state, and the safe side)
        if not math.isfinite(q.sum() + dx_r.sum() + f.sum()):
            return self.brake()  # within the rate bounds of the last state, never a jump
        configuration = self.configuration_at(q, dx_r, f, tau_m_nm)
        decision = self._solve(configuration)
        self._observe(configuration, decision.dq)
        return self._output(decision.dq, q, decision, t0)

    def configuration_at(
        self, q: np.ndarray, dx_r: np.ndarray, f: np.ndarray, tau_m_nm: np.ndarray | None = None
    ) -> Configuration:
        """This tick's configuration at q, moving at the previous command, with the force
        f and the measured torques (or None), and the reference twist dx_r as the target
        of the objectives that follow it; becomes the controller's last configuration
        (advances the load-rate filter)."""
        rate = self.load_rate.update(f) if self.load_rate is not None else None
        self.dx_r_world = dx_r
        self.stack.set_reference(dx_r)
        self.configuration = Configuration(
            self.kinematics,
            q,
            self.dq_prev,
            f_ext_world_n=f,
            f_rate_world_n_s=rate,
            wheel_speed_rad_s=self.wheel_speed_prev_rad_s,
            tau_m_nm=tau_m_nm,
        )
        return self.configuration

    def decide(self, configuration: Configuration) -> StackSolution:
        """The command this controller would give at ``configuration`` (with the targets
        its stack has now), with nothing of it kept: no previous command, no FEAE
        schedule, no counts. For comparing stacks at one and the same tick."""
        return self._solve(configuration)

    @abc.abstractmethod
    def _solve(self, configuration: Configuration) -> StackSolution:
        """The command at this configuration."""

    def _observe(self, configuration: Configuration, dq: np.ndarray) -> None:
        """The command sent, shown to what keeps memory between ticks."""
        self.stack.observe(configuration, dq, self.dt_s)

    def brake(
        self,
        q: np.ndarray | None = None,
        f_ext_world_n: np.ndarray | None = None,
        tau_m_nm: np.ndarray | None = None,
    ) -> ControlOutput:
        """The braking command (status ``fallback``, ``BoundSet.braking_command``) with
        the last command as the previous one, at ``q`` with the force ``f_ext_world_n``
        where the tick has a trusted reading (a hold), else at the last state (a tick
        without one). Zero where the bounds allow it; while the base or the arm moves
        faster than its rate bounds can stop within a tick, a deceleration inside them
        (a zero command would break them). At the reading's q, not a stale one: a row the
        stale q broke stayed broken, and the correction that keeps it from loading
        kept the joints moving for as long as the hold lasted."""
        t0 = time.perf_counter()
        if q is not None and math.isfinite(float(np.sum(q))):
            last = self.configuration
            f = last.f_ext_world_n if last is not None else np.zeros(3)
            if f_ext_world_n is not None and math.isfinite(float(np.sum(f_ext_world_n))):
                f = f_ext_world_n
            self.configuration_at(np.asarray(q, float), np.zeros(6), np.asarray(f, float),
                                  tau_m_nm)  # fmt: skip
        elif self.configuration is None:
            self.configuration_at(self.robot.q0, np.zeros(6), np.zeros(3))
        c = self.configuration.with_velocity(self.dq_prev, self.wheel_speed_prev_rad_s)
        bounds = self.stack.bounds(c, self.dt_s)
        dq = bounds.braking_command()
        return self._output(dq, c.q, StackSolution(dq, FALLBACK, bounds), t0)

    def take_over(self, other: Controller) -> None:
        """Go on from ``other``'s last command (the rate bounds start from it), keeping
        this controller's own memory (FEAE's schedule, counts, the load-rate filter)."""
        self.dq_prev = other.dq_prev.copy()
        w = other.wheel_speed_prev_rad_s
        self.wheel_speed_prev_rad_s = None if w is None else w.copy()

    def reset(self, dq_prev: np.ndarray | None = None) -> None:
        """Forget warm starts, counters, FEAE's schedule and the load-rate filter; the
        previous command becomes ``dq_prev`` (10; default: at rest)."""
        self.counts.clear()
        if self.load_rate is not None:
            self.load_rate.reset()
        self.stack.reset()
        self.dq_prev = np.zeros(self.robot.nq) if dq_prev is None else np.array(dq_prev, float)
        self.wheel_speed_prev_rad_s = None
        self.configuration = None

    # ---- shared helpers ------------------------------------------------------------
    @staticmethod
    def _excess(decision: StackSolution, dq: np.ndarray) -> float:
        if decision.excess is not None:
            return decision.excess
        return decision.bounds.excess(dq) if decision.bounds is not None else math.nan

    def _output(self, dq, q, decision: StackSolution, t0: float) -> ControlOutput:
        self.dq_prev = np.array(dq, dtype=float)
        u = self.robot.joint_to_wheel_velocity(dq, q)
        self.wheel_speed_prev_rad_s = u[: self.robot.n_wheels].copy()
        residual = decision.residual if decision.residual is not None else 0.0
        self.counts[decision.status] += 1
        if decision.failed:
            self.counts["qp_failures"] += 1
        value = self.feae.value if self.feae is not None else None
        bounds = decision.bounds
        return ControlOutput(
            u=u,
            dq=dq,
            status=decision.status,
            active_bounds=decision.active,
            solve_time_s=time.perf_counter() - t0,
            feae_h=value.h if value is not None else math.nan,
            qp_failed=decision.failed,
            primary_residual=residual,
            bound_excess=self._excess(decision, dq),
            bounds=bounds,
            primary_forced_error=decision.forced,
        )
