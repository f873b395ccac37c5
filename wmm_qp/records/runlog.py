"""The run log: one row per control tick, stored as preallocated columns.

Everything a run's metrics need is here, and nothing else: the live loop fills it, the
rerun recorder sends its columns, and ``wmm-qp inspect`` rebuilds it from a recording, so
:mod:`wmm_qp.records.metrics` computes the same numbers from either source.

Columns (name: width, unit). Frames are the world frame unless the name says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

# name -> (width, unit, description). Width 1 columns are stored 1-D.
COLUMNS: dict[str, tuple[int, str, str]] = {
    "t_s": (
        1,
        "s",
        "simulation time at the start of the tick: i control_dt_s moved by the sampling"
        " jitter (the plant's clock, at which the forces act)",
    ),
    "q": (10, "m|rad", "true configuration [x_b, y_b, theta_b, q_1..q_7]"),
    "dq": (10, "m/s|rad/s", "true generalized velocity"),
    "q_meas": (10, "m|rad", "measured configuration"),
    "tau_m_nm": (7, "Nm", "measured joint torques (actuator output + sensor noise)"),
    "tau_applied_nm": (7, "Nm", "joint torques the actuators applied (saturated)"),
    "saturated": (7, "bool", "joint torque at its limit this tick"),
    "f_true_world_n": (3, "N", "true external force on the handle (user + payload)"),
    "f_payload_world_n": (3, "N", "true payload part of f_true_world_n"),
    "f_est_world_n": (3, "N", "observer estimate, before the deadband"),
    "f_adm_world_n": (3, "N", "estimate after the deadband: the admittance input"),
    "residual": (
        1,
        "tau_lim",
        "max_j |r_j| / tau_lim_j, r = tau_d - J_m^T f_est: what of the observer's joint"
        " torques no handle force explains",
    ),
    "estimate_held": (
        1,
        "bool",
        "the estimate check (residual, magnitude, onset rate) holds the robot this tick",
    ),
    "x_ee_m": (3, "m", "end-effector position"),
    "x_d_m": (3, "m", "desired end-effector position (admittance output, eq. 5)"),
    "dx_r": (6, "m/s|rad/s", "reference twist of eq. 3 [v; w]"),
    "u_cmd": (11, "rad/s", "wheel-space command [w_fl, w_fr, w_bl, w_br, dq_1..dq_7]"),
    "feae_h": (1, "-", "FEAE objective H (eq. 29) at q"),
    "tau_w_norm": (1, "Nm", "gravity-related ||W_tau g(q_m)|| on FEAE's model (Fig. 6b)"),
    "status": (1, "code", "controller status code (wmm_qp.status.STATUSES)"),
    "active_bounds": (1, "count", "bounds active in the QP solution"),
    # the name is the recordings' (kept so that old ones read); it times more than the QP
    "solve_time_us": (
        1,
        "us",
        "wall time of the controller's whole step: the tick's state,"
        " the bounds, the QP of every level (or eq. 2), FEAE and the command",
    ),
    "tick_time_us": (1, "us", "wall time of the whole control tick"),
    "nan_command": (1, "bool", "the controller produced a non-finite command (replaced)"),
    "fault_injected": (1, "bits", "[faults] active this tick (wmm_qp.faults.FAULT_BITS)"),
    "fault_handled": (
        1,
        "bits",
        "the loop's reaction: reading refused (1 non-finite, 2 stale, 4 implausible torque)"
        " or 8 the controller raised (the zero command was sent); 16 force estimate"
        " implausible (withheld from the admittance), 32 the observer raised, 64 the"
        " estimate check holds the robot (braking)",
    ),
    "clearance_m": (
        1,
        "m",
        "smallest true distance between a robot geom and an obstacle (negative: in"
        " collision; NaN: none within 1 m, or no obstacles)",
    ),
    "self_clearance_m": (
        1,
        "m",
        "smallest true distance of the robot file's self-collision pairs (NaN: none within 0.1 m)",
    ),
    "closest_pair_m": (
        6,
        "m",
        "witness points [robot; obstacle] of the closest robot-obstacle pair within 0.3 m",
    ),
    "contact_force_n": (
        9,
        "N",
        "largest contact force on each part of the simulated robot during the tick, as the"
        " meta's contact_parts name them: [base, the 7 links, the handle] (0: no contact;"
        " NaN: a plant without contact)",
    ),
    "support_mode": (1, "bool", "the support mode holds the handle (a stumble)"),
    "handle_watchdog": (
        1,
        "bool",
        "the handle watchdog holds the robot (the handle sank below the admittance's"
        " prediction; runtime/handle_watchdog.py)",
    ),
    "handle_sink_m": (
        1,
        "m",
        "the handle's height below the admittance's prediction (the watchdog's measure;"
        " NaN without one)",
    ),
    "bound_excess": (
        1,
        "rad/s|Nm",
        "how far the command breaks the controller's bounds of the tick (0 inside)",
    ),
}


@dataclass
class RunLog:
    """Preallocated columns for ``capacity`` ticks, plus the run's metadata. The loop
    fills ``data[name][i]`` of the next row, then calls ``commit()``.

    ``meta`` holds what the metrics need besides the columns (JSON-serialisable):
    task, controller, solver, control_dt_s, duration_s, tau_lim_nm, q_lower, q_upper,
    K_d, force segments, whether an observer ran, interrupted.
    """

    capacity: int
    meta: dict[str, Any] = field(default_factory=dict)
    n: int = 0

    def __post_init__(self) -> None:
        self.data: dict[str, np.ndarray] = {}
        for name, (width, _, _) in COLUMNS.items():
            shape = (self.capacity,) if width == 1 else (self.capacity, width)
            self.data[name] = np.full(shape, np.nan)

    def commit(self) -> None:
        self.n += 1

    def __getitem__(self, name: str) -> np.ndarray:
        """The filled part of a column (a view)."""
        return self.data[name][: self.n]

    @classmethod
    def from_columns(cls, columns: dict[str, np.ndarray], meta: dict[str, Any]) -> RunLog:
        """Rebuild a log from whole columns (e.g. read back from a recording)."""
        n = len(columns["t_s"])
        log = cls(capacity=n, meta=dict(meta))
        for name, values in columns.items():
            if name in log.data:
                log.data[name][:] = np.asarray(values, dtype=float).reshape(log.data[name].shape)
        log.n = n
        return log
