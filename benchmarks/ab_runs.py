"""Whole recorded runs of an old commit against the working tree's, alternately.

Each run is a fresh ``wmm-qp run TASK --json`` process at 1 kHz control and physics with
the recording on (what the recorder's file path costs shows in the whole run's wall time,
and in the tick if it reached it); old and new alternate, ``REPEATS`` times, so that the
machine's drift hits both alike. Printed: per run the control tick's median and p99 (us,
the run's own ``tick_time_*`` metrics) and the wall time; then the medians and new/old.

    python benchmarks/ab_runs.py OLD_REV [TASK] [SECONDS] [REPEATS]

The old commit's tree is taken with ``git archive`` into a temporary folder and run with
``PYTHONPATH`` on it (same interpreter, same installed dependencies).
"""

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from old_tree import ROOT, old_tree

REV = sys.argv[1] if len(sys.argv) > 1 else "HEAD"
TASK = sys.argv[2] if len(sys.argv) > 2 else "admittance_feae.toml"
SECONDS = sys.argv[3] if len(sys.argv) > 3 else "6"
REPEATS = int(sys.argv[4]) if len(sys.argv) > 4 else 4

old = old_tree(REV, "wmm_ab_runs_")
task_1khz = old / "task_1khz.toml"
text = (ROOT / "tasks" / TASK).read_text().replace("control_dt_s = 0.01", "control_dt_s = 0.001")
task_1khz.write_text(text + "\n[plant]\nphysics_dt_s = 0.001\n" if "[plant]" not in text else text)


def one(root: Path, label: str, k: int) -> dict:
    rrd = old / f"{label}_{k}.rrd"
    env = dict(os.environ, PYTHONPATH=str(root))
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "wmm_qp.apps.cli", "run", str(task_1khz),
                          "--rrd", str(rrd), "--json", "--quiet", "--duration", SECONDS],
                         capture_output=True, text=True, env=env, cwd=old)  # fmt: skip
    wall = time.perf_counter() - t0
    m = json.loads(out.stdout)
    return {"label": label, "tick_median_us": m["tick_time_median_us"],
            "tick_p99_us": m["tick_time_p99_us"], "wall_s": wall}  # fmt: skip


rows = []
for k in range(REPEATS):
    for root, label in (
        ((old, "old"), (ROOT, "new")) if k % 2 == 0 else ((ROOT, "new"), (old, "old"))
    ):
        rows.append(one(root, label, k))
        print(json.dumps(rows[-1]), flush=True)
summary = {}
for key in ("tick_median_us", "tick_p99_us", "wall_s"):
    o = statistics.median(r[key] for r in rows if r["label"] == "old")
    n = statistics.median(r[key] for r in rows if r["label"] == "new")
    summary[key] = {"old": round(o, 3), "new": round(n, 3), "new/old": round(n / o, 3)}
print(json.dumps({"rev": REV, "task": TASK, "seconds": SECONDS, "repeats": REPEATS,
                  "medians": summary}))  # fmt: skip
