"""Every shipped task run on an old commit and on the working tree: are the logs the same bits?

Each task file in ``tasks/`` (the campaign base tasks and the live task excepted: they are
not experiments of their own, but may be named) is run with ``wmm-qp run TASK --json`` once
on the old commit's tree (``git archive``, ``PYTHONPATH`` on it, its own copy of the task
file) and once on the working tree, two at a time. Both recordings are read back and
every run-log column is compared bit for bit, except the wall-clock ones
(``solve_time_us``, ``tick_time_us``). Printed per task:
``same`` or the columns that differ with their largest absolute difference; the exit code
is 1 when any task differs.

    python benchmarks/same_bits.py OLD_REV [TASK ...] [--controller pinv] [--jobs 2]
"""

import argparse
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from old_tree import ROOT, old_tree

from wmm_qp.records.reader import read_recording_contents

WALL_CLOCK = {"solve_time_us", "tick_time_us"}
NOT_EXPERIMENTS = {"campaign.toml", "campaign_fall_risk.toml", "live.toml"}


def shipped_tasks() -> list[str]:
    return sorted(p.name for p in (ROOT / "tasks").glob("*.toml") if p.name not in NOT_EXPERIMENTS)


def run(tree: Path, task: str, rrd: Path, controller: str | None) -> int:
    env = dict(os.environ, PYTHONPATH=str(tree))
    # each tree's own task file: a task whose options moved is the same task at both
    cmd = [sys.executable, "-m", "wmm_qp", "run", str(tree / "tasks" / task)]
    cmd += ["--rrd", str(rrd), "--overwrite", "--quiet", "--json"]
    if controller:
        cmd += ["--controller", controller]
    return subprocess.run(cmd, env=env, cwd=tree, capture_output=True).returncode


def compare(a: Path, b: Path) -> list[str]:
    la, lb = read_recording_contents(a).runlog, read_recording_contents(b).runlog
    if la.n != lb.n:
        return [f"ticks {la.n} -> {lb.n}"]
    out = []
    for name in la.data:
        if name in WALL_CLOCK:
            continue
        xa, xb = la[name], lb[name]
        same = np.array_equal(xa.view(np.uint64), xb.view(np.uint64))
        if not same:
            diff = np.nanmax(np.abs(xa - xb)) if np.isfinite(xa - xb).any() else float("nan")
            out.append(f"{name} (max |diff| {diff:.3g})")
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("rev")
    ap.add_argument("tasks", nargs="*")
    ap.add_argument("--controller", default=None)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    tasks = args.tasks or shipped_tasks()
    old = old_tree(args.rev, "wmm_same_bits_")
    work = Path(tempfile.mkdtemp(prefix="wmm_same_bits_rrd_"))

    def one(task: str) -> str:
        stem = Path(task).stem
        ra, rb = work / f"{stem}_old.rrd", work / f"{stem}_new.rrd"
        with ThreadPoolExecutor(max_workers=2) as both:
            fa = both.submit(run, old, task, ra, args.controller)
            fb = both.submit(run, ROOT, task, rb, args.controller)
            ca, cb = fa.result(), fb.result()
        if ca != cb:
            return f"{task}: exit {ca} -> {cb}"
        if not (ra.exists() and rb.exists()):
            return f"{task}: no recording (exit {ca})"
        diffs = compare(ra, rb)
        return f"{task}: " + ("same" if not diffs else "DIFFERS " + ", ".join(diffs))

    with ThreadPoolExecutor(max_workers=max(1, args.jobs // 2)) as pool:
        lines = list(pool.map(one, tasks))
    for line in lines:
        print(line)
    return 1 if any(": same" not in line for line in lines) else 0


if __name__ == "__main__":
    sys.exit(main())
