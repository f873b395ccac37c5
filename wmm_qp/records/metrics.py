"""The run metrics (docs/design.md, "Metrics"), computed in one place from a :class:`RunLog`.

The live run and ``wmm-qp inspect`` (from a recording) both call :func:`compute_metrics`,
so the two cannot drift apart. A metric that does not apply to a run is ``None``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from wmm_qp.records.frequency_response import sine_response
from wmm_qp.records.runlog import RunLog
from wmm_qp.status import STATUS_CODES

METRIC_KEYS = (
    "task",
    "controller",
    "solver",
    "duration_s",
    "force_error_max_n",
    "force_error_rms_n",
    "stiffness_z_n_per_m",
    "stiffness_z_error_pct",
    "feae_h_start",
    "feae_h_end",
    "tau_w_norm_start",
    "tau_w_norm_end",
    "torque_saturation_ticks",
    "max_torque_ratio",
    "joint_limit_violations",
    "ee_drift_max_m",
    "primary_task_stuck_ticks",
    "qp_failures",
    "fallback_ticks",
    "nan_commands",
    "tick_time_median_us",
    "tick_time_p99_us",
    "fault_ticks",
    "readings_refused",
    "estimates_withheld",
    "controller_exceptions",
    "observer_exceptions",
    "command_bound_violations",
    "own_command_bound_violations",
    "max_bound_excess",
    "plant_diverged_s",
    "min_clearance_m",
    "collision_ticks",
    "contact_ticks",
    "contact_force_max_n",
    "contact_bodies",
    "min_self_clearance_m",
    "self_collision_ticks",
    "support_mode_triggers",
    "support_mode_ticks",
    "residual_max",
    "estimate_held_ticks",
    "estimate_check_trips",
    "watchdog_holds",
    "watchdog_hold_ticks",
    "held_at_end",
    "handle_drop_m",
    "overload_ratio",
    "safety_stops",
)
BOUND_TOL = 1e-6  # rad/s (or Nm on a torque row): a command this far outside a bound breaks it
JOINT_LIMIT_TOL = 1e-9  # rad: numerical slack when counting joint-limit violations
SETTLE_FRACTION = 0.5  # of a segment's hold window: the part counted as steady
BASELINE_S = 0.5  # s before a segment: its unloaded reference
# s: a window of a segment alone shorter than this (its last half would not be steady:
# the horizontal admittance's M_d / B_d is 0.5 s) gives way to a longer mixed one
MIN_ALONE_S = 1.0
# rad/s: a held arm whose fastest joint moves faster than this is not still (held_at_end)
MOVING_RAD_S = 0.1


def _finite(x: np.ndarray) -> bool:
    return x.size > 0 and bool(np.all(np.isfinite(x)))


def _float(x: Any) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


def _first_last(col: np.ndarray) -> tuple[float | None, float | None]:
    ok = np.isfinite(col)
    if not ok.any():
        return None, None
    vals = col[ok]
    return _float(vals[0]), _float(vals[-1])


def _holds(seg: dict) -> tuple[float, float] | None:
    """The interval (s) over which a segment's force is constant (a trapezoid's hold),
    or None (a shape that never holds)."""
    if seg.get("shape", "trapezoid") != "trapezoid":
        return None
    return seg["start_s"] + seg["ramp_s"], seg["end_s"] - seg["ramp_s"]


def force_windows(segments: list[dict], i: int) -> list[dict[str, Any]]:
    """The pieces of segment i's hold in each of which one combination of forces acts:
    ``window_s`` [a, b] (s), ``with`` the other segments acting (their indices), and
    ``constant`` whether every one of them is constant there (each holds over the whole
    piece). The pieces are cut at every other segment's start, end and ramp ends."""
    hold = _holds(segments[i])
    if hold is None or hold[1] <= hold[0]:
        return []
    cuts = {hold[0], hold[1]}
    for j, other in enumerate(segments):
        if j != i:
            edges = [other["start_s"], other["end_s"], *(_holds(other) or ())]
            cuts.update(c for c in edges if hold[0] < c < hold[1])
    bounds = sorted(cuts)
    out: list[dict[str, Any]] = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        acting = [
            j for j, o in enumerate(segments) if j != i and o["start_s"] < b and o["end_s"] > a
        ]
        constant = all((h := _holds(segments[j])) and h[0] <= a and h[1] >= b for j in acting)
        if out and out[-1]["with"] == acting and out[-1]["constant"] and constant:
            out[-1]["window_s"][1] = b  # a cut that changed nothing (a zero-length ramp)
        else:
            out.append({"window_s": [a, b], "with": acting, "constant": bool(constant)})
    return out


def _steady_mask(window: list[float], t: np.ndarray) -> np.ndarray:
    """Mask of the ticks in the last part (SETTLE_FRACTION) of a window of constant force."""
    a, b = window
    return (t >= a + SETTLE_FRACTION * (b - a)) & (t <= b)


def _reported(windows: list[dict]) -> dict | None:
    """The window a segment's steady numbers come from: the longest where it acts alone
    if that lasts MIN_ALONE_S, else the longest where only constant forces act with it
    (the mixture named), else none."""

    def length(w: dict) -> float:
        return w["window_s"][1] - w["window_s"][0]

    alone = [w for w in windows if not w["with"]]
    if alone and length(best := max(alone, key=length)) >= MIN_ALONE_S:
        return best
    constant = [w for w in windows if w["constant"]]
    return max(constant, key=length) if constant else None


def _steady(log: RunLog, seg: dict, mask: np.ndarray) -> tuple[list[float] | None, float | None]:
    """Mean end-effector velocity (m/s) and height change (m) over the masked ticks."""
    t, x = log["t_s"], log["x_ee_m"]
    idx = np.flatnonzero(mask)
    if idx.size < 2 or t[idx[-1]] <= t[idx[0]]:
        return None, None
    v = (x[idx[-1]] - x[idx[0]]) / (t[idx[-1]] - t[idx[0]])
    return [float(c) for c in v], float(np.mean(x[idx, 2]) - _z_before(log, seg))


def _z_before(log: RunLog, seg: dict) -> float:
    """End-effector height (m) over the 0.5 s before a segment starts (its unloaded
    reference; earlier pushes may have moved it), or at the first tick."""
    t = log["t_s"]
    mask = (t >= seg["start_s"] - BASELINE_S) & (t < seg["start_s"])
    z = log["x_ee_m"][:, 2]
    return float(np.mean(z[mask])) if mask.any() else float(z[0])


def segment_summaries(log: RunLog) -> list[dict[str, Any]]:
    """Per force segment: its steady end-effector velocity (m/s) and z offset (m) over
    the last half of the longest piece of its hold where it acts alone (else where it
    acts with other constant forces: ``steady_with`` names them), each piece of its hold
    with the forces acting there (``windows``), and the handle's horizontal travel from
    the segment's start to its end (m, whatever else acts)."""
    t = log["t_s"]
    x = log["x_ee_m"]
    out = []
    if log.n < 2:
        return out
    forces = log.meta.get("forces", [])
    for i, seg in enumerate(forces):
        entry: dict[str, Any] = {
            "kind": seg["kind"],
            "shape": seg.get("shape", "trapezoid"),
            "body": seg.get("body", "handle"),
            "start_s": seg["start_s"],
            "end_s": seg["end_s"],
            "force_world_n": list(seg["force_world_n"]),
            "steady_velocity_m_s": None,
            "steady_dz_m": None,
            "steady_window_s": None,
            "steady_with": None,
            "travel_xy_m": None,
            "windows": [],
        }
        during = np.flatnonzero((t >= seg["start_s"]) & (t <= seg["end_s"]))
        if during.size >= 2:
            entry["travel_xy_m"] = float(np.linalg.norm(x[during[-1], :2] - x[during[0], :2]))
        windows = force_windows(forces, i)
        for w in windows:
            mask = _steady_mask(w["window_s"], t)
            w["steady_velocity_m_s"], w["steady_dz_m"] = (
                _steady(log, seg, mask) if w["constant"] else (None, None)
            )
            # the forces acting there, summed (N, world; None while one of them varies)
            w["force_world_n"] = (
                [
                    float(c)
                    for c in np.sum([forces[j]["force_world_n"] for j in [i, *w["with"]]], axis=0)
                ]
                if w["constant"]
                else None
            )
        chosen = _reported(windows)
        if chosen is not None and chosen["steady_velocity_m_s"] is not None:
            a, b = chosen["window_s"]
            entry["steady_velocity_m_s"] = chosen["steady_velocity_m_s"]
            entry["steady_dz_m"] = chosen["steady_dz_m"]
            entry["steady_window_s"] = [a + SETTLE_FRACTION * (b - a), b]
            entry["steady_with"] = list(chosen["with"])
        entry["windows"] = windows
        if seg.get("shape") == "sine":
            entry["response"] = sine_response(log, seg)
        out.append(entry)
    return out


def fit_stiffness_z(log: RunLog) -> float | None:
    """K_z (N/m) from the payload segments: least squares of F_z = K dz through the
    origin over the steady window of each payload (that of ``segment_summaries``: where
    it acts alone if it does anywhere), dz from the height just before that payload (a
    payload pushing down, F_z < 0, sinks the handle, dz < 0)."""
    t = log["t_s"]
    payloads = [s for s in log.meta.get("forces", []) if s["kind"] == "payload"]
    if not payloads or log.n < 2:
        return None
    forces = log.meta.get("forces", [])
    f_parts, dz_parts = [], []
    for i, seg in enumerate(forces):
        chosen = _reported(force_windows(forces, i)) if seg["kind"] == "payload" else None
        if chosen is not None and abs(seg["force_world_n"][2]) > 0:
            mask = _steady_mask(chosen["window_s"], t)
            f_parts.append(log["f_true_world_n"][mask, 2])
            dz_parts.append(log["x_ee_m"][mask, 2] - _z_before(log, seg))
    if sum(p.size for p in f_parts) < 2:
        return None
    f_z, dz = np.concatenate(f_parts), np.concatenate(dz_parts)
    den = float(dz @ dz)
    if den <= 0 or not np.isfinite(den):
        return None
    return _float((f_z @ dz) / den)


def compute_metrics(log: RunLog) -> dict[str, Any]:
    """Every metric of ``METRIC_KEYS`` (plus ``segments`` and ``interrupted``)."""
    meta = log.meta
    m: dict[str, Any] = dict.fromkeys(METRIC_KEYS)
    m["task"] = meta.get("task")
    m["controller"] = meta.get("controller")
    m["solver"] = meta.get("solver")
    m["duration_s"] = float(log.n * meta.get("control_dt_s", 0.0))
    m["interrupted"] = bool(meta.get("interrupted", False))
    m["plant_diverged_s"] = meta.get("plant_diverged_s")  # None: the plant stayed stable
    m["overload_ratio"] = meta.get("overload_ratio")  # None: no overload experiment
    if log.n == 0:
        m["segments"] = []
        return m
    m.update(_force_metrics(log))
    m["feae_h_start"], m["feae_h_end"] = _first_last(log["feae_h"])
    m["tau_w_norm_start"], m["tau_w_norm_end"] = _first_last(log["tau_w_norm"])
    m.update(_arm_metrics(log))
    m.update(_status_metrics(log))
    m.update(_estimate_check_metrics(log))
    m.update(_watchdog_metrics(log))
    m.update(_bound_metrics(log))
    tick = log["tick_time_us"]
    tick = tick[np.isfinite(tick)]
    if tick.size:
        m["tick_time_median_us"] = float(np.median(tick))
        m["tick_time_p99_us"] = float(np.percentile(tick, 99))
    m.update(_clearance_metrics(log))
    m["handle_drop_m"] = handle_drop_m(log)
    m.update(_contact_metrics(log))
    m["segments"] = segment_summaries(log)
    return m


def _force_metrics(log: RunLog) -> dict[str, Any]:
    """The estimate's error against the true force, and the vertical stiffness."""
    m: dict[str, Any] = {}
    f_est, f_true = log["f_est_world_n"], log["f_true_world_n"]
    if log.meta.get("observer") and _finite(f_est) and _finite(f_true):
        err = f_est - f_true
        m["force_error_max_n"] = [float(v) for v in np.max(np.abs(err), axis=0)]
        m["force_error_rms_n"] = [float(v) for v in np.sqrt(np.mean(err**2, axis=0))]
    k_z = fit_stiffness_z(log)
    k_d = log.meta.get("K_d")
    if k_z is not None:
        m["stiffness_z_n_per_m"] = k_z
        if k_d and k_d[2] > 0:
            m["stiffness_z_error_pct"] = float(100.0 * abs(k_z - k_d[2]) / k_d[2])
    return m


def _arm_metrics(log: RunLog) -> dict[str, Any]:
    """The torques against their limits, the joints against theirs, the end effector's
    drift from its reference."""
    meta, m = log.meta, {}
    tau = log["tau_applied_nm"]
    if _finite(tau):
        tau_lim = np.asarray(meta["tau_lim_nm"], dtype=float)
        m["torque_saturation_ticks"] = int(np.any(log["saturated"] > 0.5, axis=1).sum())
        m["max_torque_ratio"] = float(np.max(np.abs(tau) / tau_lim))
    q = log["q"]
    lo = np.array([-np.inf if v is None else v for v in meta["q_lower"]]) - JOINT_LIMIT_TOL
    hi = np.array([np.inf if v is None else v for v in meta["q_upper"]]) + JOINT_LIMIT_TOL
    m["joint_limit_violations"] = int(np.any((q < lo) | (q > hi), axis=1).sum())
    drift = np.linalg.norm(log["x_ee_m"] - log["x_d_m"], axis=1)
    if np.isfinite(drift).any():
        m["ee_drift_max_m"] = _float(np.nanmax(drift))
    return m


def _status_metrics(log: RunLog) -> dict[str, Any]:
    """The ticks of each controller status, the NaN commands and the faults; absent
    columns (older recordings) read as NaN and count nothing."""
    status, m = log["status"], {}
    m["primary_task_stuck_ticks"] = int(np.sum(status == STATUS_CODES["primary_stuck"]))
    m["fallback_ticks"] = int(np.sum(status == STATUS_CODES["fallback"]))
    # a QP failed: the whole hierarchy (fallback sent) or its secondary level alone
    m["qp_failures"] = int(np.sum(status == STATUS_CODES["secondary_failed"])) + m["fallback_ticks"]
    m["nan_commands"] = int(np.sum(log["nan_command"] > 0.5))
    m["fault_ticks"] = int(np.sum(log["fault_injected"] > 0.5))
    handled = np.nan_to_num(log["fault_handled"], nan=0.0).astype(int)
    m["readings_refused"] = int(np.sum((handled & 7) > 0))
    m["controller_exceptions"] = int(np.sum((handled & 8) > 0))
    m["estimates_withheld"] = int(np.sum((handled & 16) > 0))
    m["observer_exceptions"] = int(np.sum((handled & 32) > 0))
    return m


def _bound_metrics(log: RunLog) -> dict[str, Any]:
    """How often and how far the commands broke the bounds of their tick."""
    m: dict[str, Any] = {}
    excess, status = log["bound_excess"], log["status"]
    if np.isfinite(excess).any():
        m["command_bound_violations"] = int(np.sum(excess > BOUND_TOL))
        # of those, the commands the controller computed itself (not a fallback's or a
        # hold's safe command)
        own = (status != STATUS_CODES["fallback"]) & (status != STATUS_CODES["safety_stop"])
        m["own_command_bound_violations"] = int(np.sum((excess > BOUND_TOL) & own))
        m["max_bound_excess"] = _float(np.nanmax(excess))
    return m


def predicted_handle_z(log: RunLog) -> np.ndarray | None:
    """The handle's height (m) the vertical admittance predicts at each tick, or None (no
    admittance, or a run that follows no force):

        z_pred(t_i) = z(t_0) + x_e,z(t_i),   M_d ddx_e + B_d dx_e + K_d x_e = F_z,true

    the admittance's own filter driven by the true vertical force, one tick behind (the
    row's position is the plant's before the tick's command acts). Its state freezes on a
    tick that held the robot (a fallback, a watchdog hold, a safety stop or a replaced
    command), as the controller's reference does: a hold keeps the handle where it was,
    and a hand let go meanwhile does not make the held handle a drop."""
    meta = log.meta
    gains = [meta.get(k) for k in ("M_d", "B_d", "K_d")]
    if log.n == 0 or not meta.get("controller") or any(g is None for g in gains):
        return None
    f_z, z = log["f_true_world_n"][:, 2], log["x_ee_m"][:, 2]
    if not (np.isfinite(f_z).all() and np.isfinite(z).all()):
        return None
    # the admittance's own step, uncompiled: reading a recording loads no compiler
    from wmm_qp.admittance_step import admittance_step

    m_d, b_d, k_d = (np.asarray(g, dtype=float) for g in gains)
    dt = float(meta["control_dt_s"])
    den = m_d / dt + b_d + k_d * dt
    holds = [STATUS_CODES[s] for s in ("fallback", "watchdog_hold", "safety_stop")]
    held = np.isin(log["status"], holds) | (log["nan_command"] > 0.5)
    # a blind start's planned bend (meta ``ready_move_s``) comes before anyone is followed:
    # the prediction starts where it leaves the handle
    start = int(np.searchsorted(log["t_s"], meta.get("ready_move_s") or 0.0))
    start = min(start, log.n - 1)
    x_e, dx_e, f = np.zeros(3), np.zeros(3), np.zeros(3)
    x, v = np.empty(3), np.empty(3)
    z_pred = np.empty(log.n)
    z_pred[: start + 1] = z[: start + 1]
    for i in range(start + 1, log.n):
        if not held[i - 1]:
            f[2] = f_z[i - 1]
            admittance_step(m_d, k_d, den, dt, math.inf, x_e, dx_e, f, x, v)
            x_e, dx_e = x.copy(), v.copy()
        z_pred[i] = z[start] + x_e[2]
    return z_pred


def handle_drop_m(log: RunLog) -> float | None:
    """The largest sink of the handle below the admittance's prediction (m, >= 0):
    max_i (z_pred(t_i) - z(t_i)) (:func:`predicted_handle_z`). The controller follows the
    deadbanded estimate, not the true force: a steady load sinks the handle
    (|F_z| - 3 N) / K_d, 2 mm less than the prediction (the safe side); the observer's
    and the servo's lag make a sudden load's sink come a few ticks late."""
    z_pred = predicted_handle_z(log)
    if z_pred is None:
        return None
    return float(max(0.0, np.max(z_pred - log["x_ee_m"][:, 2])))


def _estimate_check_metrics(log: RunLog) -> dict[str, Any]:
    """The estimate check's: the largest fit residual (fraction of tau_lim; None without
    an observer),
    the ticks it held the robot and the times it tripped from following."""
    residual = log["residual"]
    if not np.isfinite(residual).any():
        return {}
    held = np.nan_to_num(log["estimate_held"], nan=0.0) > 0.5
    return {
        "residual_max": _float(np.nanmax(residual)),
        "estimate_held_ticks": int(held.sum()),
        "estimate_check_trips": int(held[0]) + int(np.sum(held[1:] & ~held[:-1])),
        "safety_stops": _safety_stops(log),
    }


def _rising(on: np.ndarray) -> int:
    """How many times a bool column went on (a run that starts on counts once)."""
    return int(on[0]) + int(np.sum(on[1:] & ~on[:-1])) if on.size else 0


def _watchdog_metrics(log: RunLog) -> dict[str, Any]:
    """The handle watchdog's trips and hold ticks (None where it does not act), and why
    the run ends held, if it does (``held_at_end``)."""
    m: dict[str, Any] = {}
    if log.meta.get("watchdog"):
        on = np.nan_to_num(log["handle_watchdog"], nan=0.0) > 0.5
        m["watchdog_holds"] = _rising(on)
        m["watchdog_hold_ticks"] = int(on.sum())
    m["held_at_end"] = _held_at_end(log)
    return m


def _held_at_end(log: RunLog) -> str | None:
    """None if nothing holds the robot on the last tick; else which holds do, what the
    estimate reads then (the holds release once the user has let go and it reads within
    the deadband), the joints past their limits (a stop's torque reads as a force at the
    handle) or at their torque limits, and the fastest joint if the arm is not still."""
    last = {name: log[name][-1] for name in ("estimate_held", "handle_watchdog", "support_mode")}
    holds = [label for name, label in (("estimate_held", "the estimate check"),
                                       ("handle_watchdog", "the handle watchdog"),
                                       ("support_mode", "the support mode"))
             if last[name] > 0.5]  # fmt: skip
    if not holds:
        return None
    out = f"held by {' and '.join(holds)}"
    f = log["f_est_world_n"][-1]
    if np.isfinite(f).all():
        out += f": the estimate reads {np.linalg.norm(f):.0f} N"
    q, meta = log["q"][-1], log.meta
    lo = np.array([-np.inf if v is None else v for v in meta["q_lower"]]) - JOINT_LIMIT_TOL
    hi = np.array([np.inf if v is None else v for v in meta["q_upper"]]) + JOINT_LIMIT_TOL
    past = [j - 2 for j in np.flatnonzero((q < lo) | (q > hi)) if j >= 3]
    if past:
        out += f"; {_joints(past)} past the range (a stop's torque reads as a force)"
    saturated = log["saturated"][-1]
    if np.isfinite(saturated).all() and (saturated > 0.5).any():
        out += f"; {_joints(np.flatnonzero(saturated > 0.5) + 1)} at the torque limit"
    dq = np.abs(log["dq"][-1][3:])
    if np.isfinite(dq).all() and dq.max() > MOVING_RAD_S:  # held, yet not still
        out += f"; joint {int(np.argmax(dq)) + 1} moving at {dq.max():.2g} rad/s"
    return out


def _joints(numbers) -> str:
    """'joint 4' or 'joints 2, 4' (arm joints, 1..7)."""
    numbers = [int(n) for n in numbers]
    return f"joint{'s' if len(numbers) > 1 else ''} {', '.join(str(n) for n in numbers)}"


def _safety_stops(log: RunLog) -> list[dict[str, Any]]:
    """The robot's safety stops (the estimate check held it): the loop's own account
    (time, cause, figures, release) where the meta has it, else (a recording cut before
    its summary) the times the ``safety_stop`` status began, cause unknown."""
    if "safety_stops" in log.meta:
        return [dict(e) for e in log.meta["safety_stops"]]
    on = log["status"] == STATUS_CODES["safety_stop"]
    starts = np.flatnonzero(on & ~np.concatenate(([False], on[:-1])))
    return [{"t_s": float(log["t_s"][i]), "cause": None, "figures": []} for i in starts]


def _contact_metrics(log: RunLog) -> dict[str, Any]:
    """The simulated robot's contacts (None without a plant in contact, or in an older
    recording): the ticks with any, the largest force, and per part of the robot that
    touched something its ticks and largest force (N)."""
    f = log["contact_force_n"]
    if not np.isfinite(f).any():
        return {}
    f = np.nan_to_num(f, nan=0.0)
    touching = f > 0.0
    names = log.meta.get("contact_parts") or [f"part {k}" for k in range(f.shape[1])]
    return {
        "contact_ticks": int(touching.any(axis=1).sum()),
        "contact_force_max_n": float(f.max()),
        "contact_bodies": {
            names[k]: {"ticks": int(touching[:, k].sum()), "force_max_n": float(f[:, k].max())}
            for k in range(f.shape[1])
            if touching[:, k].any()
        },
    }


def _clearance_metrics(log: RunLog) -> dict[str, Any]:
    """Collisions from the true clearances (obstacles: None without any; NaN ticks, with
    nothing within range, count as clear) and the support mode's use (None when off)."""
    m: dict[str, Any] = {}
    clearance, own = log["clearance_m"], log["self_clearance_m"]
    if log.meta.get("obstacles"):
        near = clearance[np.isfinite(clearance)]
        m["min_clearance_m"] = _float(near.min()) if near.size else None
        m["collision_ticks"] = int(np.sum(near < 0.0))
    near = own[np.isfinite(own)]
    m["min_self_clearance_m"] = _float(near.min()) if near.size else None
    m["self_collision_ticks"] = int(np.sum(near < 0.0))
    if log.meta.get("support_mode"):
        on = np.nan_to_num(log["support_mode"], nan=0.0) > 0.5
        m["support_mode_ticks"] = int(on.sum())
        m["support_mode_triggers"] = int(on[0]) + int(np.sum(on[1:] & ~on[:-1]))
    return m
