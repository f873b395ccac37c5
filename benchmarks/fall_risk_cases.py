"""The fall-risk cases: surroundings that stop the base but not the arm, and users who
fall onto the cane, each run to its end and summed up in one markdown table.

Cases (task files; each row's command reruns it alone):

- (a) ``tasks/low_table.toml``: from q_feae, a 22 N lead along x from 2 s (1.5 s ramp)
  at a box at pos_m [2.5, 0, 0], size_m [0.3, 1.5, 0.15] (a table top);
- (b) ``benchmarks/fall_risk_cases/narrow_passage.toml``: a passage 0.70 m wide (the
  robot 0.64 m plus 2 x 5 cm safety distance is 0.74 m), and
  ``benchmarks/fall_risk_cases/early_corner.toml``: an L-shaped corridor whose corner the
  user turns early (the handle past the edge, the base not);
- (c) ``tasks/walking_stumble.toml``: walking with gait ripple, a stumble peaking at
  65 N down;
- (d) ``tasks/slow_lean.toml``: a lean growing over 2 s to 25 N forward and 50 N down.

Columns: ``handle_drop_m`` (the largest sink of the handle below the vertical
admittance's prediction, records/metrics.py), ticks a joint saturated in the plant,
ticks outside a joint limit, ticks in collision with an obstacle, fallback ticks,
support-mode triggers, holds (the handle watchdog's, where the run has one; then the
estimate check's trips), and the handle's horizontal travel while the run's heaviest
downward load acts (``travel_xy_m`` of that segment: a cane that runs ahead of a person
falling onto it; "-" where nothing presses down).

    python benchmarks/fall_risk_cases.py [--controller hqp] [--workers 2] [--cases a,b,c,d]
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASES = {
    "a": ["tasks/low_table.toml"],
    "b": ["benchmarks/fall_risk_cases/narrow_passage.toml",
          "benchmarks/fall_risk_cases/early_corner.toml"],
    "c": ["tasks/walking_stumble.toml"],
    "d": ["tasks/slow_lean.toml"],
}  # fmt: skip
COLUMNS = (
    ("handle drop (m)", "handle_drop_m"),
    ("saturated ticks", "torque_saturation_ticks"),
    ("joint-limit ticks", "joint_limit_violations"),
    ("collision ticks", "collision_ticks"),
    ("fallback ticks", "fallback_ticks"),
    ("support triggers", "support_mode_triggers"),
    ("watchdog holds", "watchdog_holds"),
    ("estimate-check trips", "estimate_check_trips"),
    ("travel under the heaviest load (m)", "heavy_travel_m"),
)


def one(job: tuple[str, str, str | None]) -> dict:
    """Run one case's task file (its controller overridden if given); its metrics."""
    from wmm_qp.runtime import run_task
    from wmm_qp.task import load_task

    case, rel, controller = job
    task = load_task(ROOT / rel)
    if controller:
        task = task.with_overrides(controller={"kind": controller})
    m = run_task(task).metrics
    row = {"case": case, "file": rel, "controller": m.get("controller")}
    row.update({key: m.get(key) for _, key in COLUMNS if key != "heavy_travel_m"})
    # how far the handle went while the heaviest load of the run pressed down on it
    heaviest = min(m["segments"], key=lambda s: s["force_world_n"][2], default=None)
    down = heaviest is not None and heaviest["force_world_n"][2] < 0.0
    row["heavy_travel_m"] = heaviest["travel_xy_m"] if down else None
    return row


def _cell(v) -> str:
    if v is None:
        return "-"
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def markdown(rows: list[dict], controller: str | None) -> str:
    """The table: one line per case, with the command that reruns it."""
    head = ["case", "command", *(label for label, _ in COLUMNS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cmd = f"wmm-qp run {r['file']} --json --no-rrd"
        if controller:
            cmd += f" --controller {controller}"
        cells = [r["case"], f"`{cmd}`", *(_cell(r.get(key)) for _, key in COLUMNS)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", help="override the task files' controller (pinv, hqp, wqp)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cases", default="a,b,c,d", help="which cases, comma-separated")
    a = ap.parse_args(argv)
    wanted = [c.strip() for c in a.cases.split(",") if c.strip()]
    unknown = sorted(set(wanted) - set(CASES))
    if unknown:
        ap.error(f"unknown case {', '.join(unknown)}; valid choices: {', '.join(CASES)}")
    jobs = [(c, rel, a.controller) for c in wanted for rel in CASES[c]]
    order = {rel: i for i, (_, rel, _) in enumerate(jobs)}
    rows = []
    with cf.ProcessPoolExecutor(max(1, a.workers)) as pool:
        for fut in cf.as_completed([pool.submit(one, job) for job in jobs]):
            r = fut.result()
            rows.append(r)
            print(f"{r['case']} {r['file']}: drop {_cell(r['handle_drop_m'])} m,"
                  f" saturated {r['torque_saturation_ticks']}", flush=True)  # fmt: skip
    rows.sort(key=lambda r: order[r["file"]])
    print()
    print(markdown(rows, a.controller))


if __name__ == "__main__":
    main()
