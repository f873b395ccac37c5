"""Campaign throughput (runs per minute on the local workers) of an old commit against the
working tree's, alternately, and their rows compared.

Each campaign is a fresh ``wmm-qp campaign --runs RUNS --workers WORKERS --json`` process
on the same seed; old and new alternate ``REPEATS`` times (the machine's drift hits both
alike), after one untimed one-run campaign of each (their compiled kernels cached).
Printed: per campaign its wall time and runs per minute; then the medians, new/old, and
how far the new rows are from the old (every numeric field of every run, relative to
max(|old|, 1e-9); the fields over 1e-6 listed). A campaign's processes start in a few
seconds (imports, the kernels loaded, the workers spawned): with few runs that start-up,
the same on both sides, is most of the wall time.

    python benchmarks/ab_campaign.py OLD_REV [RUNS] [WORKERS] [REPEATS] [SEED]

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

ARGS = dict(zip(("rev", "runs", "workers", "repeats", "seed"), sys.argv[1:], strict=False))
REV, RUNS = ARGS.get("rev", "HEAD"), ARGS.get("runs", "20")
WORKERS, REPEATS, SEED = (
    ARGS.get("workers", "2"),
    int(ARGS.get("repeats", 2)),
    ARGS.get("seed", "0"),
)
old = old_tree(REV, "wmm_ab_campaign_")


def one(root: Path, label: str, k: int, runs: str = RUNS) -> dict:
    out_file = old / f"{label}_{k}.jsonl"
    env = dict(os.environ, PYTHONPATH=str(root))
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "wmm_qp.apps.cli", "campaign", "--runs", runs,
                           "--workers", WORKERS, "--seed", SEED, "--json", "--quiet",
                           "--out", str(out_file)],
                          capture_output=True, text=True, env=env, cwd=root)  # fmt: skip
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        sys.exit(f"{label}: exit {done.returncode}: {done.stderr.strip()[-400:]}")
    rows = [json.loads(line) for line in out_file.read_text().splitlines() if line.strip()]
    return {"label": label, "wall_s": wall, "runs_per_min": int(runs) / wall * 60, "rows": rows}


def numbers(x, key=""):
    """(path, value) of every number in a row."""
    if isinstance(x, bool):
        yield key, float(x)
    elif isinstance(x, int | float):
        yield key, float(x)
    elif isinstance(x, dict):
        for k, v in x.items():
            yield from numbers(v, f"{key}.{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from numbers(v, f"{key}[{i}]")


def differences(old_rows: list, new_rows: list) -> dict:
    def by_run(rows):
        return {json.dumps(r.get("run", r.get("index"))): r for r in rows}

    a, b = by_run(old_rows), by_run(new_rows)
    worst, over = 0.0, []
    for run in sorted(set(a) & set(b)):
        na, nb = dict(numbers(a[run])), dict(numbers(b[run]))
        for key in na.keys() & nb.keys():
            if "time" in key or "wall" in key or key.endswith("_s_wall"):
                continue  # timings differ by nature
            x, y = na[key], nb[key]
            if x != x and y != y:
                continue
            rel = abs(x - y) / max(abs(x), 1e-9)
            worst = max(worst, rel)
            if rel > 1e-6:
                over.append({"run": run, "field": key, "old": x, "new": y})
    return {"runs": len(set(a) & set(b)), "worst_rel": worst, "over_1e-6": over[:20],
            "n_over_1e-6": len(over)}  # fmt: skip


# a tree's compiled kernels are cached by its first run (the old tree is a new folder):
# one untimed run of each first, or the first old campaign pays for the compilation
for root, label in ((old, "warm_old"), (ROOT, "warm_new")):
    one(root, label, 0, runs="1")
results = []
for k in range(REPEATS):
    for root, label in (
        ((old, "old"), (ROOT, "new")) if k % 2 == 0 else ((ROOT, "new"), (old, "old"))
    ):
        results.append(one(root, label, k))
        r = results[-1]
        print(json.dumps({k: v for k, v in r.items() if k != "rows"}), flush=True)
summary = {}
for key in ("wall_s", "runs_per_min"):
    o = statistics.median(r[key] for r in results if r["label"] == "old")
    n = statistics.median(r[key] for r in results if r["label"] == "new")
    summary[key] = {"old": round(o, 3), "new": round(n, 3), "new/old": round(n / o, 3)}
rows = {r["label"]: r["rows"] for r in results}
print(json.dumps({"rev": REV, "runs": RUNS, "workers": WORKERS, "repeats": REPEATS,
                  "medians": summary, "rows": differences(rows["old"], rows["new"])}))  # fmt: skip
