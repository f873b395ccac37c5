# ruff: noqa  (a measurement script: kept compact)
"""Closed-loop metrics of hqp/daqp-hier with FEAE's gradient every N ticks (FeaeConfig.gradient_every), the task files as they are. Usage: python benchmarks/feae_rate.py 1,10 out.json (see BENCHMARKS.md, session 2)."""

import json, sys, time
from wmm_qp.runtime.run import run_task
from wmm_qp.task import load_task

out = {}
for name in ("admittance_feae", "feae_reconfiguration"):
    for n in [int(x) for x in sys.argv[1].split(",")]:
        t = load_task(f"tasks/{name}.toml").with_overrides(
            controller={"kind": "hqp", "solver": "daqp-hier"}, feae={"gradient_every": n}
        )
        t0 = time.perf_counter()
        res = run_task(t)
        m = dict(res.metrics)
        m["wall_s"] = time.perf_counter() - t0
        out[f"{name}/{n}"] = m
        print(
            name,
            n,
            "wall",
            round(m["wall_s"], 2),
            "tick median",
            round(m["tick_time_median_us"], 1),
            file=sys.stderr,
        )
json.dump(out, open(sys.argv[2], "w"), default=float)
