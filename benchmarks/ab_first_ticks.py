"""Where the compiled kernels are loaded: an old commit against the working tree, each a
fresh process, alternately.

Each process imports the library, the runtime and the simulator (every module of
``wmm_qp.control``, ``estimation``, ``robot``, ``runtime``, ``sim``), runs TASK for SECONDS
headless, and reports: the import's time, the whole run's, the first tick's
(``tick_time_us`` of tick 0), the worst of the later ticks, and how many numba kernels of
the package were compiled or loaded from the cache during the run (numba's own
per-kernel counts, so not a timing: 0 where every kernel is typed ahead). The kernels
are in the on-disk cache for both trees (one untimed run each first), as after any first
run on a machine.

    python benchmarks/ab_first_ticks.py OLD_REV [TASK] [SECONDS] [REPEATS]

The old commit's tree is taken with ``git archive`` into a temporary folder and run with
``PYTHONPATH`` on it (same interpreter, same installed dependencies).
"""

import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from old_tree import ROOT, old_tree

REV = sys.argv[1] if len(sys.argv) > 1 else "HEAD"
TASK = sys.argv[2] if len(sys.argv) > 2 else "admittance_feae.toml"
SECONDS = float(sys.argv[3]) if len(sys.argv) > 3 else 20.0
REPEATS = int(sys.argv[4]) if len(sys.argv) > 4 else 4

CHILD = r"""
import importlib, json, pkgutil, sys, time
t0 = time.perf_counter()
from numba.core.registry import CPUDispatcher
from wmm_qp.runtime import run_task
from wmm_qp.task import load_task
for pkg in ("control", "estimation", "robot", "runtime", "sim"):
    base = importlib.import_module("wmm_qp." + pkg)
    for m in pkgutil.walk_packages(base.__path__, base.__name__ + "."):
        importlib.import_module(m.name)
t1 = time.perf_counter()

def loads():
    return sum(sum(d.stats.cache_hits.values()) + sum(d.stats.cache_misses.values())
               for name, mod in list(sys.modules.items()) if name.startswith("wmm_qp")
               for d in list(vars(mod).values())
               if isinstance(d, CPUDispatcher) and d.py_func.__module__ == name)

before = loads()
task = load_task(sys.argv[1]).with_overrides(duration_s=float(sys.argv[2]))
t2 = time.perf_counter()
result = run_task(task)
t3 = time.perf_counter()
tick_us = result.log.data["tick_time_us"][: result.log.n]
print(json.dumps({"import_s": t1 - t0, "run_s": t3 - t2, "first_tick_ms": tick_us[0] / 1e3,
                  "worst_later_tick_ms": max(tick_us[1:]) / 1e3,
                  "kernels_loaded_in_run": loads() - before}))
"""

old = old_tree(REV, "wmm_ab_first_")


def one(root: Path, seconds: float) -> dict:
    env = dict(os.environ, PYTHONPATH=str(root))
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", CHILD,
                          str(root / "tasks" / TASK), str(seconds)],
                         capture_output=True, text=True, env=env, cwd=root)  # fmt: skip
    if out.returncode != 0:
        sys.exit(f"{root}: exit {out.returncode}: {out.stderr.strip()[-400:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


trees = {"old": old, "new": ROOT}
for root in trees.values():
    one(root, 0.5)  # compile what is not cached yet
rows: dict[str, list[dict]] = {k: [] for k in trees}
for k in range(REPEATS):
    order = list(trees.items()) if k % 2 == 0 else list(trees.items())[::-1]
    for label, root in order:
        r = one(root, SECONDS)
        rows[label].append(r)
        print(label, {key: round(v, 3) for key, v in r.items()}, flush=True)
print(f"\n{TASK}, {SECONDS} s, medians of {REPEATS} (old = {REV}):")
for key in rows["old"][0]:
    o = statistics.median(r[key] for r in rows["old"])
    n = statistics.median(r[key] for r in rows["new"])
    ratio = f"{n / o:.3f}" if o else "-"
    print(f"  {key:<24} old {o:10.3f}   new {n:10.3f}   new/old {ratio}")
