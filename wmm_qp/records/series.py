"""The plots' series: display-only values derived from the run log's columns, batch by
batch (the columns stay the data of record), and an envelope of each for the layout's
final axes (:mod:`wmm_qp.records.plot_frames`).

A series is an entity ``/plots/...`` of ``Scalars`` with one value per name of its
:data:`STYLES` entry. Most are sent at every tick; the solve time is a rolling statistic
sent ``SOLVE_STAT_HZ`` times a second: the median and the maximum of the last
``SOLVE_WINDOW_S`` of solves, in ms (single ticks vary from 0.7 to 10 ms, which as a line
is a zig-zag). Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.records.runlog import RunLog

AXES = ("x", "y", "z")
RGB = {"x": (230, 60, 60), "y": (60, 170, 60), "z": (60, 90, 230)}
EST_COLOR = (255, 150, 30)  # the estimate: orange, everywhere
PUSH_COLOR = (90, 220, 255)  # the user's push (true): light cyan, readable on the dark theme
PAYLOAD_COLOR = (235, 90, 235)  # the payload (true): magenta
HANDLE_COLOR = (205, 205, 255)  # the handle (its trail, its height): pale lavender, no force's
BASE_COLOR = (130, 205, 120)  # the base (its trail): green
REFERENCE_COLOR = (150, 150, 150)
LIMIT_COLOR = (230, 50, 50)
CLEARANCE_COLOR = (230, 40, 40)
SAFETY_COLOR = (250, 200, 30)
SUPPORT_COLOR = (250, 200, 30)
JOINT_COLORS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40),
                (148, 103, 189), (140, 86, 75), (227, 119, 194)]  # fmt: skip
SOLVE_WINDOW_S = 1.0
SOLVE_STAT_HZ = 10.0
ENVELOPE_BINS = 400  # time bins of a series' envelope over the run


@dataclass(frozen=True)
class Style:
    """How a series is drawn: a name, a colour and a width per value, and whether zoomed
    out it keeps each bin's maximum (events of a few ticks stay visible)."""

    names: tuple[str, ...]
    colors: tuple[tuple[int, int, int], ...]
    widths: tuple[float, ...] | None = None
    keep_max: bool = False


def styles(n_arm: int) -> dict[str, Style]:
    """Every display series' style, by entity."""
    joints = tuple(f"joint {j + 1}" for j in range(n_arm))
    jc = tuple(JOINT_COLORS[j % len(JOINT_COLORS)] for j in range(n_arm))
    out = {
        f"/plots/force_{a}": Style((f"estimate f_{a}", f"true f_{a} (push + payload)",
                                    f"payload f_{a}"),
                                   (EST_COLOR, PUSH_COLOR, PAYLOAD_COLOR), (2.0, 2.0, 1.5))
        for a in AXES
    }  # fmt: skip
    out |= {
        "/plots/force_error_n": Style(("|f_est - f_true|",), (EST_COLOR,)),
        "/plots/handle_z_m": Style(("handle z", "reference z (x_d)"),
                                   (HANDLE_COLOR, REFERENCE_COLOR), (2.0, 1.5)),
        "/plots/velocity": Style(("handle v_x", "F_x/B_d", "handle v_y", "F_y/B_d"),
                                 (RGB["x"], (255, 170, 170), RGB["y"], (170, 240, 170)),
                                 (2.0, 1.2, 2.0, 1.2)),
        "/plots/trail_xy": Style(("base x", "base y", "handle x", "handle y"),
                                 (RGB["x"], RGB["y"], (255, 170, 170), (170, 240, 170))),
        "/plots/torque_ratio/joints": Style(joints, jc, keep_max=True),
        "/plots/torque_ratio/limit": Style(("limit",), (LIMIT_COLOR,), (1.5,)),
        "/plots/joint_range/joints": Style(joints, jc),
        "/plots/joint_range/limit": Style(("lower", "upper"), (LIMIT_COLOR,) * 2, (1.5, 1.5)),
        "/plots/wheel_speed": Style(("front left", "front right", "back left", "back right"),
                                    tuple(JOINT_COLORS[:4])),
        "/plots/feae_h_x100": Style(("H x 100",), ((150, 120, 230),), (2.0,)),
        "/plots/clearance": Style(("to the obstacles", "safety distance d_s", "self (arm, base)"),
                                  (CLEARANCE_COLOR, SAFETY_COLOR, (120, 180, 255)),
                                  (2.0, 1.5, 1.5)),
        "/plots/support_mode": Style(("support mode (1: holding the handle)",),
                                     (SUPPORT_COLOR,), (2.0,), keep_max=True),
        "/plots/solve_time_ms": Style((f"median of {SOLVE_WINDOW_S:g} s", f"max of"
                                       f" {SOLVE_WINDOW_S:g} s", "control period"),
                                      ((120, 200, 255), (255, 120, 90), LIMIT_COLOR),
                                      (2.0, 1.5, 1.0)),
    }  # fmt: skip
    return out


class Envelope:
    """The min and max of a series per time bin over ``[0, duration_s]``: enough to place
    a plot's legend where no line runs, and its axis."""

    def __init__(self, duration_s: float, width: int) -> None:
        self.duration_s = max(float(duration_s), 1e-9)
        self.lo = np.full((ENVELOPE_BINS, width), np.inf)
        self.hi = np.full((ENVELOPE_BINS, width), -np.inf)
        self.t_end_s = 0.0

    def add(self, t_s: np.ndarray, values: np.ndarray) -> None:
        ok = np.isfinite(t_s)
        if not ok.any():
            return
        b = np.clip((t_s[ok] / self.duration_s * ENVELOPE_BINS).astype(int), 0, ENVELOPE_BINS - 1)
        v = values[ok]
        np.fmin.at(self.lo, b, v)
        np.fmax.at(self.hi, b, v)
        self.t_end_s = max(self.t_end_s, float(np.max(t_s[ok])))

    def bins(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(bin start times, lo, hi) of the bins holding data (finite), per value."""
        t = np.arange(ENVELOPE_BINS) * self.duration_s / ENVELOPE_BINS
        return t, self.lo, self.hi


class DisplaySeries:
    """``batch(runlog, start, stop)`` gives each series' rows (``None``: every row of the
    batch; else the row offsets within it) and values; it keeps what spans batches (the
    handle's last position for its speed, the last window of solve times) and every
    series' :class:`Envelope`."""

    def __init__(self, meta: dict, tau_lim_nm: np.ndarray, q_lower: np.ndarray,
                 q_upper: np.ndarray, n_arm: int, safety_m: float | None) -> None:  # fmt: skip
        self.dt_s = float(meta.get("control_dt_s") or 0.01)
        b_d = meta.get("B_d")
        self._b_d = np.asarray(b_d, dtype=float) if b_d is not None else np.full(3, np.nan)
        self._tau_lim = np.asarray(tau_lim_nm, dtype=float)
        self.n_arm = n_arm
        q_lo, q_hi = np.asarray(q_lower, float)[-n_arm:], np.asarray(q_upper, float)[-n_arm:]
        self._q_lo, self._q_span = q_lo, np.where(np.isfinite(q_hi - q_lo), q_hi - q_lo, np.nan)
        self.safety_m = safety_m
        self.obstacles = bool(meta.get("obstacles"))
        self.support = bool(meta.get("support_mode"))
        self._x_prev: tuple[float, np.ndarray] | None = None
        self._window = max(1, int(round(SOLVE_WINDOW_S / self.dt_s)))
        self._every = max(1, int(round(1.0 / (SOLVE_STAT_HZ * self.dt_s))))
        self._solve_tail = np.zeros(0)  # the solve times (ms) before this batch, last window
        self._duration = float(meta.get("duration_s") or 1.0)
        self.envelopes: dict[str, Envelope] = {}

    def batch(self, log: RunLog, start: int, stop: int) -> dict[str, tuple]:
        d = {name: log.data[name][start:stop] for name in (
            "t_s", "f_est_world_n", "f_true_world_n", "f_payload_world_n", "f_adm_world_n",
            "x_ee_m", "x_d_m", "tau_applied_nm", "q", "u_cmd", "feae_h", "clearance_m",
            "self_clearance_m", "support_mode", "solve_time_us")}  # fmt: skip
        t = d["t_s"]
        out: dict[str, np.ndarray] = {}
        f_est, f_true, f_pay = d["f_est_world_n"], d["f_true_world_n"], d["f_payload_world_n"]
        for i, a in enumerate(AXES):
            out[f"/plots/force_{a}"] = np.stack([f_est[:, i], f_true[:, i], f_pay[:, i]], axis=1)
        out["/plots/force_error_n"] = np.linalg.norm(f_est - f_true, axis=1)[:, None]
        x = d["x_ee_m"]
        out["/plots/handle_z_m"] = np.stack([x[:, 2], d["x_d_m"][:, 2]], axis=1)
        # the handle's speed (backward difference of its position, across batches too)
        t_prev = np.concatenate(([self._x_prev[0]] if self._x_prev else [np.nan], t[:-1]))
        x_prev = np.vstack(([self._x_prev[1]] if self._x_prev else [np.full(3, np.nan)], x[:-1]))
        v = (x - x_prev) / (t - t_prev)[:, None]
        self._x_prev = (float(t[-1]), x[-1].copy())
        f_b = d["f_adm_world_n"] / self._b_d
        out["/plots/velocity"] = np.stack([v[:, 0], f_b[:, 0], v[:, 1], f_b[:, 1]], axis=1)
        q = d["q"]
        out["/plots/trail_xy"] = np.column_stack([q[:, 0], q[:, 1], x[:, 0], x[:, 1]])
        out["/plots/torque_ratio/joints"] = np.abs(d["tau_applied_nm"]) / self._tau_lim
        out["/plots/joint_range/joints"] = (q[:, -self.n_arm :] - self._q_lo) / self._q_span
        out["/plots/wheel_speed"] = d["u_cmd"][:, :4]
        out["/plots/feae_h_x100"] = 100.0 * d["feae_h"][:, None]
        if self.obstacles:
            d_s = np.full(len(t), self.safety_m if self.safety_m is not None else np.nan)
            out["/plots/clearance"] = np.column_stack([d["clearance_m"], d_s,
                                                       d["self_clearance_m"]])  # fmt: skip
        if self.support:
            out["/plots/support_mode"] = np.nan_to_num(d["support_mode"], nan=0.0)[:, None]
        sent = {entity: (None, values) for entity, values in out.items()}
        solve = self._solve_stats(start, d["solve_time_us"] * 1e-3)
        if solve is not None:
            sent["/plots/solve_time_ms"] = solve
        for entity, (rows, values) in sent.items():
            self._envelope(entity, t if rows is None else t[rows], values)
        return sent

    def _solve_stats(self, start: int, ms: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Rows (offsets in the batch) every ``1 / SOLVE_STAT_HZ`` s and, at each, the
        median and max of the last window's finite solve times (ms) and the period."""
        rows = np.flatnonzero((start + np.arange(len(ms))) % self._every == 0)
        allms = np.concatenate([self._solve_tail, ms])
        offset = len(self._solve_tail)
        self._solve_tail = allms[-(self._window - 1) :] if self._window > 1 else np.zeros(0)
        if rows.size == 0:
            return None
        stats = np.full((rows.size, 3), np.nan)
        stats[:, 2] = self.dt_s * 1e3
        for k, r in enumerate(rows):
            w = allms[max(0, offset + r - self._window + 1) : offset + r + 1]
            w = w[np.isfinite(w)]
            if w.size:
                stats[k, 0], stats[k, 1] = np.median(w), np.max(w)
        return rows, stats

    def add_column(self, entity: str, t: np.ndarray, values: np.ndarray) -> None:
        """Add values sent as they are (a run-log column a plot shows) to ``entity``'s
        envelope."""
        self._envelope(entity, t, values.reshape(len(t), -1))

    def _envelope(self, entity: str, t: np.ndarray, values: np.ndarray) -> None:
        env = self.envelopes.get(entity)
        if env is None:
            env = self.envelopes[entity] = Envelope(self._duration, values.shape[1])
        env.add(t, values)
