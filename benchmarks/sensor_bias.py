"""Torque-sensor biases against the estimate check: which are caught, and how far each
moves the robot.

A bias of each height on each arm joint's torque sensor, as a step or a ramp (over
``RAMP_S``), from t = 0 for ``BIAS_S`` seconds, on the campaign's base task
(``tasks/campaign.toml``: hqp on daqp-hier from q_feae, no tare) with nobody touching the
handle; the run goes on ``AFTER_S`` seconds past the bias. "caught": the estimate check
held the robot at least once; "refused": the reading guard refused the readings instead
(a bias beyond 1.25 tau_lim: the wrist joints' 20 Nm); "travel": the largest horizontal
distance of the handle from where it started (mm), over the whole run.

    python benchmarks/sensor_bias.py [--workers 2] [--heights 5,10,20,30,40] [--markdown]
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import sys

import numpy as np

BIAS_S, AFTER_S, RAMP_S = 2.0, 0.5, 1.0


def one(args: tuple[int, float, str, tuple]) -> dict:
    """Run one bias scenario; its row."""
    from wmm_qp.apps.campaign import BASE_TASK
    from wmm_qp.runtime import run_task
    from wmm_qp.sim.forces import ForceSchedule, ForceSegment
    from wmm_qp.task import load_task

    joint, height, shape, force = args
    faults = {
        "tau_spike_at_s": 0.0,
        "tau_spike_duration_s": BIAS_S,
        "tau_spike_joint": joint,
        "tau_spike_nm": height,
        "tau_spike_ramp_s": RAMP_S if shape == "ramp" else 0.0,
    }
    segments = [ForceSegment(0.0, BIAS_S + AFTER_S, f, ramp_s=0.5, kind=k) for k, f in force]
    task = load_task(BASE_TASK).with_overrides(
        duration_s=BIAS_S + AFTER_S, faults=faults, forces=ForceSchedule(segments)
    )
    res = run_task(task)
    x = res.log["x_ee_m"][:, :2]
    m = res.metrics
    return {
        "joint": joint,
        "bias_nm": height,
        "shape": shape,
        "caught": bool(m["estimate_check_trips"]),
        "refused": bool(m["readings_refused"]),
        "held_s": m["estimate_held_ticks"] * task.control_dt_s,
        "travel_mm": 1e3 * float(np.max(np.linalg.norm(x - x[0], axis=1))),
        "f_est_max_n": float(np.nanmax(np.linalg.norm(res.log["f_est_world_n"], axis=1))),
        "residual_max": m["residual_max"],
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--heights", default="5,10,20,30,40", help="bias heights (Nm), comma-separated")
    ap.add_argument("--joints", default="1,2,3,4,5,6,7")
    ap.add_argument("--markdown", action="store_true", help="print the summary as a table")
    a = ap.parse_args(argv)
    heights = [float(h) for h in a.heights.split(",")]
    joints = [int(j) for j in a.joints.split(",")]
    # the largest first: they say most, should the run be cut short
    jobs = [(j, h, s, ()) for h in sorted(heights)[::-1] for j in joints for s in ("step", "ramp")]
    rows = []
    with cf.ProcessPoolExecutor(a.workers) as pool:
        for fut in cf.as_completed([pool.submit(one, job) for job in jobs]):
            r = fut.result()
            rows.append(r)
            print(
                f"joint {r['joint']} {r['bias_nm']:5.1f} Nm {r['shape']:4}:"
                f" caught={r['caught']!s:5}"
                f" held {r['held_s']:4.2f} s, travel {r['travel_mm']:7.1f} mm,"
                f" |f_est| max {r['f_est_max_n']:6.1f} N,"
                f" residual max {r['residual_max']:5.3f} tau_lim",
                file=sys.stderr,
                flush=True,
            )
    # the summary: per joint and shape, the heights caught and the worst travel
    print("| joint | shape | " + " | ".join(f"{h:g} Nm" for h in heights) + " |")
    print("|---|---|" + "---:|" * len(heights))
    for j in joints:
        for s in ("step", "ramp"):
            cells = []
            for h in heights:
                (r,) = [r for r in rows if (r["joint"], r["bias_nm"], r["shape"]) == (j, h, s)]
                what = "caught" if r["caught"] else "refused" if r["refused"] else "passed"
                cells.append(f"{what}, {r['travel_mm']:.1f} mm")
            print(f"| {j} | {s} | " + " | ".join(cells) + " |")
    worst = max(rows, key=lambda r: r["travel_mm"])
    print(
        f"\nworst travel {worst['travel_mm']:.1f} mm: joint {worst['joint']},"
        f" {worst['bias_nm']:g} Nm {worst['shape']}; caught {sum(r['caught'] for r in rows)},"
        f" refused {sum(r['refused'] and not r['caught'] for r in rows)} of {len(rows)}"
    )


if __name__ == "__main__":
    main()
