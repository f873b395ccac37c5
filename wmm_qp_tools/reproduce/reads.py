"""What a row of the reproduction table reads from its run: ``read(result) -> ours``, and
the explanations a row gives when it is not reproduced."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from wmm_qp.runtime.run import RunResult

Read = Callable[[RunResult], "float | None"]


def metric(key: str, index: int | None = None) -> Read:
    """A metric of the run (one axis of a vector metric with ``index``)."""
    if index is None:
        return lambda result: result.metrics[key]
    return lambda result: result.metrics[key][index]


def metric_ratio(numerator: str, denominator: str) -> Read:
    """metrics[numerator] / metrics[denominator]."""
    return lambda result: result.metrics[numerator] / result.metrics[denominator]


def feae_gain_pct(result: RunResult) -> float:
    """The increase of FEAE's H over the run: 100 (H_end / H_start - 1) %."""
    m = result.metrics
    return 100.0 * (m["feae_h_end"] / m["feae_h_start"] - 1.0)


def segment(result: RunResult, kind: str, axis: int, force_n: float) -> dict | None:
    """The run's force segment of ``kind`` whose world force on ``axis`` is ``force_n``."""
    for seg in result.metrics["segments"]:
        if seg["kind"] == kind and abs(seg["force_world_n"][axis] - force_n) < 1e-9:
            return seg
    return None


def speed_cm_s(axis: int, force_n: float) -> Read:
    """The steady speed (cm/s) along ``axis`` under the user's push of ``force_n``."""

    def read(result: RunResult) -> float | None:
        seg = segment(result, "user", axis, force_n)
        if seg is None or seg["steady_velocity_m_s"] is None:
            return None
        return 100.0 * seg["steady_velocity_m_s"][axis]

    return read


def sink_cm(payload_n: float) -> Read:
    """How far the handle sinks (cm, down positive) under a payload of ``payload_n``
    (negative: down)."""

    def read(result: RunResult) -> float | None:
        seg = segment(result, "payload", 2, payload_n)
        return None if seg is None or seg["steady_dz_m"] is None else -100.0 * seg["steady_dz_m"]

    return read


def saturated_ticks(joint: int) -> Read:
    """The ticks at which the joint's torque saturated."""
    return lambda result: int(np.sum(result.log["saturated"][:, joint] > 0.5))


def rest_torque_nm(joint: int) -> Read:
    """Mean |tau| of a joint before the first force acts (the arm at rest, Fig. 11)."""

    def read(result: RunResult) -> float | None:
        log = result.log
        forces = log.meta.get("forces", [])
        t_end = min((f["start_s"] for f in forces), default=log["t_s"][-1])
        mask = (log["t_s"] >= 1.0) & (log["t_s"] < t_end)
        if not mask.any():
            return None
        return float(np.mean(np.abs(log["tau_applied_nm"][mask, joint])))

    return read


def estimate_reason(payload_n: float) -> Callable[[RunResult], str]:
    """Why a payload's displacement is off: what the observer read during the hold, and
    whether the joints left their ranges (a limit stop's torque reads as external force)."""
    return lambda result: _estimate_text(result, segment(result, "payload", 2, payload_n))


def _estimate_text(result: RunResult, seg: dict | None) -> str:
    if seg is None:
        return "the segment is missing from the run"
    log = result.log
    t = log["t_s"]
    hold = (t >= seg["start_s"] + 0.5 * (seg["end_s"] - seg["start_s"])) & (t <= seg["end_s"] - 0.5)
    f_est = float(np.mean(log["f_est_world_n"][hold, 2])) if hold.any() else float("nan")
    text = (
        f"the observer read {f_est:.2f} N for the {seg['force_world_n'][2]:g} N payload, and "
        "the admittance sinks the handle by the estimate over K_d"
    )
    lo = np.array([-np.inf if v is None else v for v in log.meta["q_lower"]])
    hi = np.array([np.inf if v is None else v for v in log.meta["q_upper"]])
    q_seg = log["q"][t <= seg["end_s"]]
    jl = int(np.any((q_seg < lo) | (q_seg > hi), axis=1).sum())
    if jl:
        text += (
            f"; eq. 2 ignores joint limits and had joints past them for {jl} ticks by the "
            "segment's end (a limit stop's torque reads as an external force)"
        )
    q0, q_start = log["q"][0, 3:], log["q"][np.argmax(t >= seg["start_s"]), 3:]
    moved = float(np.max(np.abs(q_start - q0)))
    if moved > 0.02:
        text += (
            f"; the arm had moved {moved:.2f} rad from its start before the payload "
            "(eq. 2 shares the base's motion during the pushes with the arm), and the "
            "model error's bias changes with the configuration"
        )
    return text


def gravity_start_note(result: RunResult) -> str:
    """Why the absolute weighted gravity torque is not the paper's."""
    return (
        "not comparable in absolute terms: Table 1's W_tau on Kinova's published Gen3 "
        f"parameters gives {result.metrics['tau_w_norm_start']:.2f} Nm at q0 (the paper's "
        "scaling of Fig. 6b is not stated); the ratio above is what FEAE changes"
    )
