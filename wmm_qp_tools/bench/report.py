"""The result's ratios, its targets and its human-readable tables."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from wmm_qp_tools.bench.candidates import PHASES

TARGETS = {
    "hqp_over_mink_median": 1.0,
    "peer2_over_mink_median": 0.5,
    "warm_p99_over_median": 2.0,
    "long_ticks_over_1ms": 0,
    "rtf_recording_on": 5.0,
}


def _median(section: dict, name: str) -> float:
    e = section.get(name)
    return float(e["median_us"]) if e and e.get("n") else float("nan")


def ratios(result: dict[str, Any]) -> dict[str, Any]:
    """Median ratios: each full tick / pinv; each hqp full tick, peer2 and wqp / mink's
    best (the faster of its daqp and proxqp); the floor / mink."""
    full, single = result["full_tick"], result["single_level"]
    pinv = _median(full, "pinv")
    mink = {n: _median(single, n) for n in single if n.startswith("mink/")}
    finite = {n: v for n, v in mink.items() if np.isfinite(v)}
    best_name = min(finite, key=finite.get) if finite else None
    best = finite[best_name] if best_name else float("nan")
    out: dict[str, Any] = {
        "mink_reference": best_name,
        "over_pinv": {},
        "hqp_over_mink": {},
        "peer2_over_mink": {},
        "wqp_over_mink": {},
        "floor_over_mink": {},
    }
    for n in full:
        out["over_pinv"][n] = _median(full, n) / pinv
        if n.startswith("hqp/"):
            out["hqp_over_mink"][n] = _median(full, n) / best
    for n in single:
        for prefix in ("peer2", "wqp"):
            if n.startswith(prefix + "/"):
                out[f"{prefix}_over_mink"][n] = _median(single, n) / best
    for n in result.get("floor", {}):
        out["floor_over_mink"][n] = _median(result["floor"], n) / best
    peer = result.get("peer_env") or {}
    if peer:
        # each library against the mink timed in its own process (the common yardstick)
        yard = _median(peer, "mink@peer/daqp")
        out["peer_env_over_its_mink"] = {n: _median(peer, n) / yard for n in peer}
        out["mink@peer_over_mink"] = yard / _median(single, "mink/daqp")
    return out


def _best(d: dict) -> tuple[str | None, float]:
    d = {k: v for k, v in d.items() if np.isfinite(v)}
    if not d:
        return None, float("nan")
    k = min(d, key=d.get)
    return k, d[k]


def targets(result: dict[str, Any]) -> dict[str, Any]:
    """The performance targets against this run, on the best backend for each."""
    r = result["ratios"]
    out: dict[str, Any] = {}
    for key, ratio in (
        ("hqp_over_mink_median", "hqp_over_mink"),
        ("peer2_over_mink_median", "peer2_over_mink"),
    ):
        name, v = _best(r[ratio])
        out[key] = {
            "target": TARGETS[key],
            "value": v,
            "candidate": name,
            "met": bool(v <= TARGETS[key]),
        }
    worst, where = 0.0, None
    for group in ("full_tick", "single_level", "floor"):
        for n, e in result.get(group, {}).items():
            if e.get("n") and e["p99_us"] / e["median_us"] > worst:
                worst, where = e["p99_us"] / e["median_us"], f"{group}:{n}"
    out["warm_p99_over_median"] = {
        "target": TARGETS["warm_p99_over_median"],
        "value": worst,
        "candidate": where,
        "met": bool(worst <= 2.0),
    }
    lt = result.get("long_ticks")
    if lt:
        out["long_ticks_over_1ms"] = {
            "target": 0,
            "value": lt["over_1ms"],
            "over_1ms_cpu": lt["over_1ms_cpu"],
            "ticks": lt["ticks"],
            "candidate": lt["candidate"],
            "met": lt["over_1ms"] == 0 and lt["ticks"] >= 100000,
        }
    on = result["rtf"].get("recording_on")
    if on:
        out["rtf_recording_on"] = {
            "target": TARGETS["rtf_recording_on"],
            "value": on["rtf"],
            "met": bool(on["rtf"] >= TARGETS["rtf_recording_on"]),
        }
    return out


def _row(name: str, e: dict, ratio: str = "", note: str = "") -> str:
    if e.get("error"):
        return f"  {name:<24} error: {e['error']}"
    if e.get("truncated"):
        note = f"(stopped after {e['n']} ticks: time budget) " + note
    cold = e.get("cold", {}).get("median_us", float("nan"))
    return (
        f"  {name:<24} {e['median_us']:9.1f} {e['p99_us']:9.1f} {e['max_us']:9.1f}"
        f" {cold:9.1f}  {ratio:<24} {note}"
    )


def _statuses(e: dict) -> str:
    st = {k: v for k, v in e.get("statuses", {}).items() if k != "ok" and v}
    text = " ".join(f"{k}={v}" for k, v in sorted(st.items()))
    return text or (f"failures={e['failures']}" if e.get("failures") else "")


def format_table(result: dict[str, Any]) -> str:
    """The human-readable tables (us)."""
    r, m = result["ratios"], result["meta"]
    head = f"  {'candidate':<24} {'median':>9} {'p99':>9} {'max':>9} {'cold':>9}  ratios (median)"
    lines = [
        f"wmm-qp bench: {m['replay_ticks']} replayed ticks ({', '.join(m['scenarios'])}),"
        f" {m['command_ticks']} warm ticks per candidate, 1 kHz, times in us",
        "",
        "full tick (guard, observer, admittance, reference, controller, command)",
        head,
    ]
    for n, e in result["full_tick"].items():
        parts = [f"/pinv {r['over_pinv'].get(n, float('nan')):.2f}"]
        if n in r["hqp_over_mink"]:
            parts.append(f"/mink {r['hqp_over_mink'][n]:.2f}")
        lines.append(_row(n, e, "  ".join(parts), _statuses(e)))
    lines += ["", f"the peers' problems (from q to dq); ratio to {r.get('mink_reference')}", head]
    for n, e in result["single_level"].items():
        key = "peer2_over_mink" if n.startswith("peer2") else "wqp_over_mink"
        ratio = f"/mink {r[key][n]:.2f}" if n in r.get(key, {}) else ""
        lines.append(_row(n, e, ratio, _statuses(e)))
    for n, e in result.get("floor", {}).items():
        lines += [
            "",
            "floor: the QP call alone on the hqp tick's arrays",
            head,
            _row(n, e, f"/mink {r['floor_over_mink'].get(n, float('nan')):.2f}"),
        ]
    if result.get("peer_env"):
        yard = "each / the mink in its process"
        lines += ["", f"the peer environment's process ({yard}; mink/daqp here = 1)", head]
        for n, e in result["peer_env"].items():
            ratio = f"/mink {r['peer_env_over_its_mink'].get(n, float('nan')):.2f}"
            lines.append(_row(n, e, ratio, _statuses(e)))
        lines.append(f"  mink there / mink here: {r['mink@peer_over_mink']:.2f}")
        for k, c in result.get("peer_commands", {}).items():
            if k != "versions":
                lines.append(
                    f"  commands {k}: median rel. difference {c['median_rel']:.2g}, max "
                    f"{c['max_rel']:.2g}, {c['within_1e-6']}/{c['compared']} ticks within "
                    f"1e-6 ({c['no_solution']} without a solution)"
                )
    lines += ["", "hqp tick phases (median / p99 us; exclusive of the nested calls)"]
    for n, ph in result["phases"].items():
        cells = [
            f"{p[:12]}={ph[p]['median_us']:.0f}/{ph[p]['p99_us']:.0f}"
            for p in PHASES
            if p in ph and ph[p].get("n")
        ]
        lines.append(f"  {n:<20} " + " ".join(cells))
    lines += _long_and_rtf_lines(result)
    lines += ["", "targets"]
    for k, v in result["targets"].items():
        cand = f" [{v['candidate']}]" if v.get("candidate") else ""
        val = v["value"]
        val_s = f"{val:.3g}" if isinstance(val, float) else str(val)
        verdict = "met" if v["met"] else "NOT met"
        lines.append(f"  {k:<24} {val_s:>8} (target {v['target']}){cand}: {verdict}")
    return "\n".join(lines)


def _long_and_rtf_lines(result: dict[str, Any]) -> list[str]:
    lines = []
    lt = result.get("long_ticks")
    if lt:
        lines += [
            "",
            f"long run: {lt['ticks']} consecutive {lt['candidate']} ticks (gc on): "
            f"{lt['over_1ms']} over 1 ms ({lt['over_1ms_during_gc']} during a gc, "
            f"{lt.get('over_1ms_cpu', 'n/a')} over 1 ms of CPU time), "
            f"{lt['over_500us']} over 500 us, worst {lt['worst_us']:.0f} us, "
            f"median {lt['median_us']:.1f}, p99 {lt['p99_us']:.1f}",
        ]
    rtf = result.get("rtf", {})
    if rtf.get("recording_on"):
        lines += [
            "",
            f"closed loop {Path(rtf['task']).name}, {rtf['seconds']} s at 1 kHz control "
            "and physics: real-time factor (whole run / tick loop only)",
        ]
        for key in ("recording_on", "recording_off", "other_recording_on", "other_recording_off"):
            if key in rtf:
                v = rtf[key]
                solver = rtf.get("other_solver") if key.startswith("other_") else rtf.get("solver")
                lines.append(
                    f"  {key.removeprefix('other_'):<14} {v['rtf']:6.2f} / "
                    f"{v['rtf_loop']:6.2f}   control tick median "
                    f"{v['tick_median_us']:.0f} us  [{solver}]"
                )
    return lines
