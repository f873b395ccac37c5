"""The measured frequency response of the horizontal admittance against its model.

Runs a task with ``sine`` force segments (default tasks/frequency_response.toml: 20 N in
x at 0.1, 0.5 and 1 Hz), or reads a recording of one (``--rrd``), and prints per sine
segment the gain and phase from the true force and from the observer's estimate to the
end-effector velocity (the segments' ``response`` metrics, wmm_qp/records/
frequency_response.py) next to the admittance's 1 / (M_d s + B_d) of the task's
[admittance] on the force's axis; the observer's own phase is their difference. With
``--png`` it draws them (Bode-like: model lines, measured points).

    python benchmarks/frequency_response.py [TASK] [--rrd RUN.rrd] [--png PATH] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from wmm_qp.records.frequency_response import admittance_response  # noqa: E402
from wmm_qp.task import load_task  # noqa: E402


def measure(task_path: Path, rrd: Path | None) -> tuple[list[dict], object]:
    """Rows of model and measured gain/phase, one per sine segment, and the task."""
    task = load_task(task_path)
    if rrd is not None:
        from wmm_qp.records.inspection import inspect_recording

        _, metrics = inspect_recording(rrd)
    else:
        from wmm_qp.runtime.run import run_task

        metrics = run_task(task).metrics
    rows = []
    for seg in metrics["segments"]:
        r = seg.get("response")
        if r is None:
            continue
        axis = int(np.argmax(np.abs(seg["force_world_n"])))
        m_d, b_d = task.admittance.M_d[axis], task.admittance.B_d[axis]
        gain, phase = admittance_response(m_d, b_d, r["frequency_hz"])
        rows.append({"axis": "xyz"[axis], "M_d": m_d, "B_d": b_d, "model_gain_m_s_per_n": gain,
                     "model_phase_deg": phase, **r})  # fmt: skip
    return rows, task


def _mm(x: float | None) -> str:
    return "-" if x is None else f"{1e3 * x:.3f}"


def _deg(x: float | None) -> str:
    return "-" if x is None else f"{x:+.1f}"


def table(rows: list[dict]) -> str:
    head = ("f (Hz)", "model |G| mm/s/N", "model deg", "true->v |G|", "true->v deg",
            "est->v |G|", "est->v deg", "observer deg", "|F| N")  # fmt: skip
    out = [" | ".join(head), " | ".join("---" for _ in head)]
    for r in rows:
        out.append(" | ".join([
            f"{r['frequency_hz']:g}", _mm(r["model_gain_m_s_per_n"]), _deg(r["model_phase_deg"]),
            _mm(r["gain_m_s_per_n"]), _deg(r["phase_deg"]), _mm(r["gain_est_m_s_per_n"]),
            _deg(r["phase_est_deg"]), _deg(r["observer_phase_deg"]),
            f"{r['force_amplitude_n']:.2f}",
        ]))  # fmt: skip
    return "\n".join(out)


def plot(rows: list[dict], task, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_g, ax_p) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    f = np.logspace(-2, math.log10(3.0), 200)
    for m_d, b_d in sorted({(r["M_d"], r["B_d"]) for r in rows}):
        model = [admittance_response(m_d, b_d, x) for x in f]
        label = f"model 1/(M_d s + B_d), M_d = {m_d:g}, B_d = {b_d:g}"
        ax_g.loglog(f, [1e3 * g for g, _ in model], "k-", label=label)
        ax_p.semilogx(f, [p for _, p in model], "k-")
        # the observer as a first-order lag at its pole: what the true force's points add
        pole = task.observer.pole_1_s
        lagged = [
            p - math.degrees(math.atan(2 * math.pi * x / pole))
            for x, (_, p) in zip(f, model, strict=True)
        ]
        ax_p.semilogx(f, lagged, "k--", label=f"model x observer 1/(1 + s/{pole:g})")
    fr = [r["frequency_hz"] for r in rows]
    for gkey, pkey, style, label in (
        ("gain_m_s_per_n", "phase_deg", "o", "measured, from the true force"),
        ("gain_est_m_s_per_n", "phase_est_deg", "x", "measured, from the estimate"),
    ):
        if all(r[gkey] is not None for r in rows):
            ax_g.loglog(fr, [1e3 * r[gkey] for r in rows], style, ms=8, label=label)
            ax_p.semilogx(fr, [r[pkey] for r in rows], style, ms=8)
    ax_g.set_ylabel("|v / F| (mm/s per N)")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (Hz)")
    for ax in (ax_g, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    ax_g.legend(fontsize=8)
    ax_p.legend(fontsize=8)
    ax_g.set_title(f"{task.name}: end-effector velocity per push force")
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("task", nargs="?", default=str(ROOT / "tasks" / "frequency_response.toml"))
    ap.add_argument("--rrd", type=Path, help="a recording of the task (else it is run)")
    ap.add_argument("--png", type=Path, help="write a Bode-like plot here")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = ap.parse_args()
    rows, task = measure(Path(args.task), args.rrd)
    print(json.dumps(rows) if args.json else table(rows))
    if args.png is not None:
        plot(rows, task, args.png)
        print(f"plot: {args.png}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
