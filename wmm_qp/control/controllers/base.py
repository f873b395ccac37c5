"""The controller interface and what every redundancy-resolution controller shares:
the per-tick configuration (J, static torque, FEAE), the bounds, the output."""

from __future__ import annotations

import abc
import math
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np

from wmm_qp.control.constraints import (
    AccelerationTorqueLimit,
    JointPositionLimit,
    JointSpeedLimit,
    TorqueLimit,
    WheelAccelerationLimit,
    WheelSpeedLimit,
)
from wmm_qp.control.controllers.config import ControllerConfig
from wmm_qp.control.controllers.status import FALLBACK, ControlOutput
from wmm_qp.control.feae import Feae, FeaeConfig
from wmm_qp.control.objectives import WmmConfiguration

_ACTIVE_TOL = 1e-7
_HUGE = 1e300  # stands for an infinite bound in Bounds.active


@dataclass
class Bounds:
    """This tick's hard bounds on dq: lb <= dq <= ub, G dq <= h (velocity units).

    ``h`` is already softened where q violates a torque bound; ``h_raw`` is not.
    ``torque_rows`` is the slice of G holding the torque rows (empty without them)."""

    lb: np.ndarray
    ub: np.ndarray
    G: np.ndarray
    h: np.ndarray
    h_raw: np.ndarray
    box_from_position: np.ndarray  # per entry: the position bound is the tighter one
    row_names: list[str]
    torque_rows: slice
    violated_rows: np.ndarray  # indices into G
    # the reachable previous command (inside every bound; None without acceleration bounds)
    d_ref: np.ndarray | None = None

    def active(self, dq: np.ndarray, names: list[str], pos_names, speed_names) -> tuple:
        """Names of the bounds dq touches (within 1e-7, relative above 1). An infinite
        entry of lb / ub is clamped to +-1e300 first: never active, no inf - inf."""
        out = []
        ub = np.minimum(self.ub, _HUGE)
        lb = np.maximum(self.lb, -_HUGE)
        up = (dq >= ub - _ACTIVE_TOL * np.maximum(1.0, np.abs(ub))).nonzero()[0]
        lo = (dq <= lb + _ACTIVE_TOL * np.maximum(1.0, np.abs(lb))).nonzero()[0]
        from_pos = self.box_from_position
        for i in up.tolist():
            out.append((pos_names if from_pos[i] else speed_names)[i] + "_upper")
        for i in lo.tolist():
            out.append((pos_names if from_pos[i] else speed_names)[i] + "_lower")
        h = self.h
        slack = self.G @ dq - h
        rows = (slack >= -_ACTIVE_TOL * np.maximum(1.0, np.abs(h))).nonzero()[0]
        row_names = self.row_names
        for i in rows.tolist():
            out.append(row_names[i])
        return tuple(out)

    def braking_command(self) -> np.ndarray:
        """The safe command: t* d_ref with the smallest t in [0, 1] that every bound
        allows (zero when they allow it). The bounds are convex and hold at d_ref, so they
        hold on an interval [t*, 1] of the segment; t* > 0 only where an acceleration
        bound forbids stopping within one tick: every joint and wheel then slows down
        along its previous command as fast as the tightest of them allows."""
        d = self.d_ref
        if d is None:
            return np.zeros_like(self.lb)
        t = 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            # t d_i >= lb_i with lb_i > 0 (so d_i > 0), t d_i <= ub_i with ub_i < 0
            t = max(t, float(np.max(np.where(self.lb > 0, self.lb / d, 0.0), initial=0.0)))
            t = max(t, float(np.max(np.where(self.ub < 0, self.ub / d, 0.0), initial=0.0)))
            # t g_k <= h_k with h_k < 0 (so g_k <= h_k < 0)
            g = self.G @ d
            t = max(t, float(np.max(np.where(self.h < 0, self.h / g, 0.0), initial=0.0)))
        return min(t, 1.0) * d

    def violations(self, dq: np.ndarray, tol: float = 1e-9) -> list[int]:
        """Indices of the G rows that dq breaks against the unsoftened bounds."""
        return list(np.flatnonzero(self.G @ dq - self.h_raw > tol))


def _norm(x: np.ndarray) -> float:
    """||x|| of a real vector, as np.linalg.norm computes it (sqrt of x . x)."""
    return math.sqrt(x @ x)  # IEEE sqrt: np.sqrt's result


def _largest_scale(g: np.ndarray, room: np.ndarray) -> float:
    """The largest a in [0, 1] with a g <= room, given room >= 0 (up to rounding)."""
    room = np.maximum(room, 0.0)
    over = g > room
    if not over.any():
        return 1.0
    return max(0.0, min(1.0, float(np.min(room[over] / g[over]))))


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
        tau = self.filter_s
        self.rate_n_s = (tau * self.rate_n_s + (f_world_n - self._f_last)) / (tau + self.dt_s)
        self._f_last[:] = f_world_n
        return self.rate_n_s


class Controller(abc.ABC):
    """u = step(q, dx_r, f_ext): one tick of redundancy resolution.

    Args:
        cfg: the [controller] table.
        feae: the [feae] table (FEAE's dq_N, eq. 30, is the secondary objective).
        robot: the controller's RobotModel (may differ from the plant's).
        dt_s: control period (s); position bounds are velocity bounds over it.
    """

    kind = ""

    def __init__(self, cfg: ControllerConfig, feae: FeaeConfig, robot, dt_s: float) -> None:
        if not (np.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be positive and finite, got {dt_s!r}")
        self.cfg, self.feae_cfg, self.robot, self.dt_s = cfg, feae, robot, float(dt_s)
        self.feae = Feae(robot, feae)
        self.configuration = WmmConfiguration(robot, self.feae)
        self.position_limit = JointPositionLimit(
            robot, cfg.joint_limit_margin_rad, cfg.joint_limit_gain
        )
        self.speed_limit = JointSpeedLimit(robot, cfg.speed_scale)
        self.wheel_limit = WheelSpeedLimit(robot, cfg.speed_scale)
        self.torque_limit = (
            TorqueLimit(robot, cfg.torque_margin, cfg.torque_horizon_s)
            if cfg.torque_bound
            else None
        )
        self.load_rate = LoadRate(cfg.torque_load_rate_filter_s, self.dt_s)
        self.accel_limit = (
            AccelerationTorqueLimit(robot, cfg.accel_torque_margin, cfg.accel_torque_time_s)
            if cfg.accel_torque_time_s > 0
            else None
        )
        self.wheel_accel_limit = WheelAccelerationLimit(robot) if cfg.wheel_accel_bound else None
        self.dq_prev = np.zeros(robot.nq)  # the previous command (rest at start)
        # the previous command's wheel speeds; None: derive them from dq_prev at this q
        self._u_wheels_prev: np.ndarray | None = np.zeros(robot.n_wheels)
        self.feae_idle, self._slow_s, self._h_idle, self._rate_f = False, 0.0, np.nan, 0.0
        self._needs_rate = cfg.torque_load_rate or (cfg.headroom_task and cfg.kind != "pinv")
        self.w_tau = np.asarray(robot.params.w_tau, dtype=float)
        # joint-velocity weights of the secondary level: base 1, arm arm_velocity_weight
        self.joint_weight = np.ones(robot.nq)
        self.joint_weight[robot.n_base :] = cfg.arm_velocity_weight
        self._pos_names = [n.removesuffix("_position") + "_position" for n in
                           self.position_limit.variable_names()]  # fmt: skip
        self._speed_names = self.speed_limit.variable_names()
        self.counts: Counter = Counter()  # status -> ticks
        self.last_bounds: Bounds | None = None
        self._residual_of: tuple | None = None  # (dq, ||J dq - dx_r||) of this tick's solve
        # the G rows' names, in the order bounds() stacks them (fixed by the config)
        self._row_names = self.wheel_limit.row_names()
        if self.torque_limit is not None:
            self._row_names += self.torque_limit.row_names()
        if self.wheel_accel_limit is not None:
            self._row_names += self.wheel_accel_limit.row_names()
        self._n_torque_rows = 0 if self.torque_limit is None else len(self.torque_limit.row_names())

    # ---- per tick ------------------------------------------------------------------
    def step(self, q: np.ndarray, dx_r: np.ndarray, f_ext_world_n: np.ndarray) -> ControlOutput:
        """The command for this tick; always finite (see status.py for the statuses)."""
        t0 = time.perf_counter()
        q = np.asarray(q, dtype=float)
        dx_r = np.asarray(dx_r, dtype=float)
        f = np.asarray(f_ext_world_n, dtype=float)
        if not (np.isfinite(q).all() and np.isfinite(dx_r).all() and np.isfinite(f).all()):
            out = self._output(np.zeros(self.robot.nq), q if np.isfinite(q).all() else
                               self.robot.q0, FALLBACK, (), t0, qp_failed=False)  # fmt: skip
            return out
        rate = self.load_rate.update(f) if self._needs_rate else None
        c = self.configuration
        c.dq_prev = self.dq_prev
        c.update(q, f, f_rate_world_n_s=rate, feae_gradient=not self.feae_idle)
        bounds = self.bounds()
        self.last_bounds = bounds
        dq, status, active, failed = self._solve(dx_r, bounds)
        self._track_feae_convergence(dq)
        return self._output(dq, q, status, active, t0, failed, dx_r)

    def _track_feae_convergence(self, dq: np.ndarray) -> None:
        """FEAE idles once the command raises H by less than ``converged_rate_per_s`` of H
        per second, low-passed over ``converged_hold_s`` (its constrained optimum: the arm
        then stays still instead of creeping, and the gradient is saved), and wakes when H
        falls ``resume_drop`` below where it idled. Off when converged_rate_per_s = 0."""
        cfg, c = self.feae_cfg, self.configuration
        if cfg.converged_rate_per_s <= 0 or not cfg.enabled or c.feae is None:
            return
        h = c.feae.h
        if self.feae_idle:
            if h < self._h_idle * (1.0 - cfg.resume_drop):
                self.feae_idle, self._slow_s = False, 0.0
            return
        rate = float(c.feae.grad_qm @ dq[self.robot.n_base :]) / max(abs(h), 1e-12)
        # the per-tick rate is noisy (sensor noise moves dq): low-pass it over the hold time
        a = self.dt_s / (cfg.converged_hold_s + self.dt_s)
        self._rate_f = rate if self._slow_s == 0.0 else self._rate_f + a * (rate - self._rate_f)
        self._slow_s += self.dt_s
        if self._slow_s >= cfg.converged_hold_s and self._rate_f < cfg.converged_rate_per_s:
            self.feae_idle, self._h_idle = True, h

    @abc.abstractmethod
    def _solve(self, dx_r: np.ndarray, bounds: Bounds) -> tuple[np.ndarray, str, tuple, bool]:
        """(dq, status, active bound names, qp_failed) at the updated configuration."""

    def brake(self) -> ControlOutput:
        """The command for a tick without a trusted reading (status ``fallback``): the
        braking command (``Bounds.braking_command``) of bounds rebuilt at the last
        configuration with the last command as the previous one. Zero where the bounds
        allow it; while the base or the arm moves faster than its acceleration bounds
        can stop within a tick, a deceleration inside them (a zero command would break
        them)."""
        t0 = time.perf_counter()
        c = self.configuration
        c.dq_prev = self.dq_prev
        bounds = self.bounds()
        self.last_bounds = bounds
        return self._output(bounds.braking_command(), c.q_now, FALLBACK, (), t0, False)

    def reset(self, dq_prev: np.ndarray | None = None) -> None:
        """Forget warm starts, counters and the load-rate filter; the previous command
        becomes ``dq_prev`` (10; default: at rest)."""
        self.counts.clear()
        self.load_rate.reset()
        self.configuration.forget_feae_gradient()
        self.feae_idle, self._slow_s, self._h_idle, self._rate_f = False, 0.0, np.nan, 0.0
        self.dq_prev = np.zeros(self.robot.nq) if dq_prev is None else np.array(dq_prev, float)
        self._u_wheels_prev = None

    # ---- shared helpers ------------------------------------------------------------
    def bounds(self) -> Bounds:
        c, dt = self.configuration, self.dt_s
        lb_p, ub_p = self.position_limit.compute_bounds(c, dt)
        lb_s, ub_s = self.speed_limit.compute_bounds(c, dt)
        lb, ub = np.maximum(lb_p, lb_s), np.minimum(ub_p, ub_s)
        from_pos = (ub_p < ub_s) | (lb_p > lb_s)
        G_w, h_w = self.wheel_limit.compute_rows(c, dt)
        names = self._row_names
        # this tick's G, h, h_raw at their full height, the limits' rows copied in
        n_w = G_w.shape[0]
        n_wt = n_w + self._n_torque_rows
        G_all = np.empty((len(names), G_w.shape[1]))
        h_all, h_raw_all = np.empty(len(names)), np.empty(len(names))
        G, h, h_raw = G_all[:n_wt], h_all[:n_wt], h_raw_all[:n_wt]
        G[:n_w], h[:n_w], h_raw[:n_w] = G_w, h_w, h_w
        if self.torque_limit is None:
            torque_rows, violated = slice(0, 0), np.zeros(0, dtype=int)
        else:
            G[n_w:], h[n_w:] = self.torque_limit.compute_rows(c, dt)
            h_raw[n_w:] = self.torque_limit.h_raw
            torque_rows = slice(n_w, n_wt)
            violated = n_w + self.torque_limit.violated.nonzero()[0]
        d_ref = None
        if self.accel_limit is not None or self.wheel_accel_limit is not None:
            d_ref = self._reachable_previous(lb, ub, G, h)
            # only where the base's part alone breaks a row
            np.maximum(h, G @ d_ref, out=h)
        if self.accel_limit is not None:
            # a box (K_v is diagonal), softened to admit the reachable previous command
            lo_a, hi_a = self.accel_limit.compute_box(c)
            lb = np.minimum(np.maximum(lb, lo_a), d_ref)
            ub = np.maximum(np.minimum(ub, hi_a), d_ref)
        if self.wheel_accel_limit is not None:
            # rows around the previous wheel speeds, widened to admit the same point
            if self._u_wheels_prev is None:
                B = self.wheel_accel_limit.wheel_matrix(float(c.q_now[2]))
                self._u_wheels_prev = B @ self.dq_prev[: self.robot.n_base]
            c.wheel_speed_prev_rad_s = self._u_wheels_prev
            G_a, h_a = self.wheel_accel_limit.compute_rows(c, dt)
            G_all[n_wt:], h_raw_all[n_wt:] = G_a, h_a
            np.maximum(h_a, G_a @ d_ref, out=h_all[n_wt:])
        G, h, h_raw = G_all, h_all, h_raw_all
        return Bounds(lb, ub, G, h, h_raw, from_pos, names, torque_rows, violated, d_ref)

    def _reachable_previous(self, lb, ub, G, h) -> np.ndarray:
        """A point near the previous command that the other bounds allow: d =
        clip(dq_prev), its base part scaled by the largest a_b in [0, 1] that the base's
        own rows (wheel speeds) allow, then its arm part by the largest a_a in [0, 1] that
        the remaining rows allow with the base at a_b d_b. A row that the base's part
        alone breaks (a torque row's small yaw term under a horizontal force) is widened
        by that much in ``bounds``: the wheels cannot change faster than a_max anyway, so
        the arm's torque row gives way, not the wheel rows. The acceleration rows (arm
        torque, wheels) are widened to admit this point, so they can slow a change of
        command but never make the QP infeasible."""
        nb = self.robot.n_base
        d = np.minimum(np.maximum(self.dq_prev, lb), ub)  # np.clip's numbers
        G_b, G_a = G[:, :nb], G[:, nb:]
        base_only = ~G_a.any(axis=1)
        g_b = G_b @ d[:nb]
        a_b = _largest_scale(g_b[base_only], h[base_only])
        if a_b != 1.0:  # (x * 1.0 is x: the common case skips the product and g_b)
            d[:nb] *= a_b
            g_b = G_b @ d[:nb]
        a_a = _largest_scale(G_a @ d[nb:], h - g_b)
        if a_a != 1.0:
            d[nb:] *= a_a
        return d

    def _output(self, dq, q, status, active, t0, qp_failed, dx_r=None) -> ControlOutput:
        c = self.configuration
        self.dq_prev = np.array(dq, dtype=float)
        u = self.robot.joint_to_wheel_velocity(dq, q)
        self._u_wheels_prev = u[: self.robot.n_wheels].copy()
        kept = self._residual_of
        if dx_r is None:
            residual = 0.0
        elif kept is not None and kept[0] is dq:  # _solve computed it for this very dq
            residual = kept[1]
        else:
            residual = _norm(c.J @ dq - dx_r)
        self._residual_of = None
        self.counts[status] += 1
        if qp_failed:
            self.counts["qp_failures"] += 1
        return ControlOutput(
            u=u,
            dq=dq,
            status=status,
            active_bounds=active,
            solve_time_s=time.perf_counter() - t0,
            feae_h=c.feae.h if c.feae is not None else float("nan"),
            tau_w_norm=_norm(self.w_tau * c.tau_s_nm),
            qp_failed=qp_failed,
            primary_residual=residual,
            tau_s_nm=c.tau_s_nm.copy(),
        )

    def _active(self, dq: np.ndarray, bounds: Bounds) -> tuple:
        return bounds.active(dq, bounds.row_names, self._pos_names, self._speed_names)
