"""The response of the end effector to a sinusoidal force: gain and phase per sine segment.

Over a whole number of periods of a ``sine`` segment's hold (from SETTLE_S after its
ramp to its end; the admittance's transient, M_d / B_d = 0.5 s, is gone by then), each
signal s(t) projected on the force's direction u = F / |F| is fitted by least squares
to c_0 + c_1 t + a sin(w t) + b cos(w t) (the offset and drift terms take what is not at
w), which gives its phasor S = b - j a at w = 2 pi f. The end effector's velocity phasor
is V = j w X (X the position's: no numerical derivative), and

    gain = |V| / |F|  (m/s per N),   phase = arg(V / F)  (deg),

from the true force at the handle and from the observer's estimate; the estimate's own
``observer_gain`` = |F_est| / |F| and ``observer_phase_deg`` = arg(F_est / F). The
admittance's model is 1 / (M_d j w + B_d) per axis (K_d = 0 in the plane).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from wmm_qp.records.runlog import RunLog

SETTLE_S = 2.0  # s after a sine's ramp before its response is measured
MIN_PERIODS = 1  # whole periods needed for a measurement


def _phasor(t: np.ndarray, s: np.ndarray, w: float) -> complex:
    """Phasor S of s(t) = Re(S e^{j w t}) + c_0 + c_1 t, least squares."""
    a = np.column_stack([np.ones_like(t), t - t[0], np.sin(w * t), np.cos(w * t)])
    coef, *_ = np.linalg.lstsq(a, s, rcond=None)
    return complex(coef[3], -coef[2])


def sine_window(seg: dict) -> tuple[float, float] | None:
    """The measured interval (s) of a sine segment: whole periods ending at its hold's end."""
    f = seg.get("frequency_hz") or 0.0
    if seg.get("shape") != "sine" or f <= 0:
        return None
    a, b = seg["start_s"] + seg["ramp_s"] + SETTLE_S, seg["end_s"] - seg["ramp_s"]
    periods = math.floor((b - a) * f + 1e-9)
    if periods < MIN_PERIODS:
        return None
    return b - periods / f, b


def sine_response(log: RunLog, seg: dict) -> dict[str, Any] | None:
    """Gain and phase of a sine segment (module docstring), or None when it holds fewer
    than MIN_PERIODS whole periods after settling or its signals are not finite."""
    window = sine_window(seg)
    force = np.asarray(seg["force_world_n"], dtype=float)
    if window is None or not np.linalg.norm(force) > 0:
        return None
    t = log["t_s"]
    if t.size < 2 or t[-1] < window[1] - 1.5 * (t[1] - t[0]):  # the run ended before it
        return None
    mask = (t >= window[0]) & (t < window[1])
    if mask.sum() < 8:
        return None
    u = force / np.linalg.norm(force)
    w = 2.0 * math.pi * seg["frequency_hz"]
    tm = t[mask]
    signals = {k: log[k][mask] @ u for k in ("x_ee_m", "f_true_world_n", "f_est_world_n")}
    if not all(np.isfinite(s).all() for k, s in signals.items() if k != "f_est_world_n"):
        return None
    v = 1j * w * _phasor(tm, signals["x_ee_m"], w)
    f_true = _phasor(tm, signals["f_true_world_n"], w)
    out: dict[str, Any] = {
        "frequency_hz": seg["frequency_hz"],
        "window_s": list(window),
        "force_amplitude_n": float(abs(f_true)),
    }
    out["gain_m_s_per_n"], out["phase_deg"] = _gain_phase(v / f_true)
    out["gain_est_m_s_per_n"] = out["phase_est_deg"] = None
    out["observer_gain"] = out["observer_phase_deg"] = None
    if log.meta.get("observer") and np.isfinite(signals["f_est_world_n"]).all():
        f_est = _phasor(tm, signals["f_est_world_n"], w)
        out["gain_est_m_s_per_n"], out["phase_est_deg"] = _gain_phase(v / f_est)
        out["observer_gain"], out["observer_phase_deg"] = _gain_phase(f_est / f_true)
    return out


def admittance_response(m_d: float, b_d: float, frequency_hz: float) -> tuple[float, float]:
    """Gain (m/s per N) and phase (deg) of 1 / (M_d s + B_d) at s = j 2 pi f."""
    return _gain_phase(1.0 / (m_d * 2j * math.pi * frequency_hz + b_d))


def _gain_phase(h: complex) -> tuple[float, float]:
    return float(abs(h)), float(math.degrees(math.atan2(h.imag, h.real)))
