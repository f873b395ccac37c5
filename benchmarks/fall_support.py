"""Leans, falls and brisk walks against the support mode and the handle watchdog.

Each member replaces the forces of ``tasks/stumble.toml`` (hqp on daqp-hier from the
FEAE configuration, tared over 1 s). Per member: when the true downward load first
reaches the rated lean (``[support] rated_lean_n``, 40 N), when the support mode
triggered and the latency between, the mode's triggers, the watchdog's holds and the
largest sink of the handle below the admittance's prediction (the last two absent on a
tree without the watchdog), the saturated ticks, and the handle's horizontal travel
from start to end (how far the cane ran ahead).

    python benchmarks/fall_support.py [--markdown] [--only NAME,NAME]

It uses only what the tree before the sustained trigger had as well, so the same
command on that tree gives the "before" column of docs/design.md, section 9.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def _members() -> dict:
    """name -> (force segments, duration_s)."""
    from wmm_qp.sim.forces import ForceSegment as S

    def walk(lead, ripple, hz, down, t1, axis=0):
        amp = [0.0, 0.0, 0.0]
        amp[axis] = ripple
        return S(2.0, t1, tuple(amp), ramp_s=1.0, shape="sine", frequency_hz=hz,
                 offset_world_n=(lead[0], lead[1], -down))  # fmt: skip

    def lean(f, t0, ramp, t1):
        return S(t0, t1, tuple(f), ramp_s=ramp)

    return {
        "lean 25 fwd 50 down over 1 s": ([lean((25, 0, -50), 2.0, 1.0, 8.0)], 9.0),
        "lean 25 fwd 50 down over 2 s": ([lean((25, 0, -50), 2.0, 2.0, 8.0)], 9.0),
        "lean 25 fwd 50 down over 4 s": ([lean((25, 0, -50), 2.0, 4.0, 10.0)], 11.0),
        "lean 15 fwd 20 side 50 down over 3 s": ([lean((15, 20, -50), 2.0, 3.0, 9.0)], 10.0),
        "lean 25 side 45 down over 2 s": ([lean((0, -25, -45), 2.0, 2.0, 8.0)], 9.0),
        "fall 20 fwd 10 side 80 down in 0.3 s": ([lean((20, -10, -80), 2.0, 0.3, 5.0)], 7.0),
        "fall 15 back 10 side 60 down in 0.15 s": ([lean((-15, 10, -60), 2.0, 0.15, 5.0)], 7.0),
        "lean 20 fwd 35 down (within)": ([lean((20, 0, -35), 2.0, 1.0, 8.0)], 9.0),
        "lean 25 fwd 5 side 38 down in 0.2 s (within)": (
            [lean((25, 5, -38), 2.0, 0.2, 6.0)], 7.0),
        "lean 50 down, let go in 0.05 s": ([lean((0, 0, -50), 2.0, 1.0, 5.05)], 7.0),
        "brisk walk 40 N, 25 N 2 Hz ripple, 15 down": ([walk((40, 0), 25, 2.0, 15, 12.0)], 13.0),
        "brisk walk 28+28 N, 20 N 1 Hz side ripple, 20 down": (
            [walk((28, 28), 20, 1.0, 20, 12.0, axis=1)], 13.0),
        "walk 30 N, 20 N 1.5 Hz ripple, then 45 more down over 1.5 s": (
            [walk((30, 0), 20, 1.5, 10, 10.0), lean((10, 0, -45), 5.0, 1.5, 9.0)], 11.0),
        "walk 25 N, 15 N 1.5 Hz ripple, a 0.6 s stumble to 60 down": (
            [walk((25, 0), 15, 1.5, 10, 10.0), S(5.0, 5.6, (20, 0, -50), shape="bump")], 9.0),
    }  # fmt: skip


def one(name: str, segments, duration_s: float) -> dict:
    """Run one member; its row."""
    from wmm_qp.runtime import run_task
    from wmm_qp.sim.forces import ForceSchedule
    from wmm_qp.task import load_task

    task = load_task("tasks/stumble.toml")
    task = task.with_overrides(forces=ForceSchedule(segments), duration_s=duration_s)
    result = run_task(task)
    log, m = result.log, result.metrics
    t, down = log["t_s"], -log["f_true_world_n"][:, 2]
    rated = getattr(task.support, "rated_lean_n", 40.0)
    on = log["support_mode"] > 0.5
    crossed = float(t[np.argmax(down >= rated)]) if (down >= rated).any() else None
    triggered = float(t[np.argmax(on)]) if on.any() else None
    sink = log.data.get("handle_sink_m")
    sink = sink[: log.n] if sink is not None else None
    x = log["x_ee_m"]
    return {
        "member": name,
        "crossed_s": crossed,
        "triggered_s": triggered,
        "latency_s": None if None in (crossed, triggered) else triggered - crossed,
        "triggers": m["support_mode_triggers"],
        "watchdog_holds": m.get("watchdog_holds"),
        "sink_max_mm": 1e3 * float(np.nanmax(sink))
        if sink is not None and np.isfinite(sink).any()
        else None,
        "saturated_ticks": m["torque_saturation_ticks"],
        "travel_m": float(np.linalg.norm(x[-1, :2] - x[0, :2])),
    }


def _fmt(v) -> str:
    if v is None:
        return "-"
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--markdown", action="store_true", help="a Markdown table")
    ap.add_argument("--only", default="", help="comma-separated member names")
    args = ap.parse_args(argv)
    members = _members()
    names = [n for n in args.only.split(",") if n] or list(members)
    cols = ("member", "crossed_s", "triggered_s", "latency_s", "triggers", "watchdog_holds",
            "sink_max_mm", "saturated_ticks", "travel_m")  # fmt: skip
    if args.markdown:
        print("| " + " | ".join(cols) + " |")
        print("|" + "---|" * len(cols))
    for name in names:
        row = one(name, *members[name])
        cells = [_fmt(row[c]) for c in cols]
        print("| " + " | ".join(cells) + " |" if args.markdown else "  ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
