# ruff: noqa  (a measurement script: kept compact)
"""A/B in one run of the whole control tick: the package of an old commit (OLD_REV,
default 155f08f, extracted with git archive into /tmp and imported as ``wmm_qp_old``)
against the working tree's ``wmm_qp``, each building its own bench candidates on the same
samples, interleaved by the new bench.time_rounds. Usage:

    python benchmarks/ab_tick.py [TICKS] > result.json     (the table on stderr)
    python benchmarks/ab_tick.py rtf [SECONDS] [REPEATS]   closed-loop real-time factor

Candidates: hqp/daqp-hier, hqp/daqp, hqp/proxsuite, wqp/daqp-hier full ticks, pinv, the
single-level wqp/daqp-hier, and mink/daqp (the reference). Statuses are printed beside
the ratios: the same problems give the same statuses when results are unchanged. See
BENCHMARKS.md."""

import dataclasses
import json
import os
import pathlib
import subprocess
import sys
import tarfile
import io

REV = os.environ.get("OLD_REV", "155f08f")
ROOT = pathlib.Path(__file__).resolve().parent.parent
OLD = pathlib.Path(f"/tmp/wmm_ab_{REV}")


def extract_old() -> None:
    """The old commit's wmm_qp/, robots/, tasks/ under OLD, wmm_qp renamed wmm_qp_old."""
    if (OLD / "wmm_qp_old").exists():
        return
    tar = subprocess.run(
        ["git", "-C", str(ROOT), "archive", REV, "wmm_qp", "robots", "tasks"],
        capture_output=True,
        check=True,
    ).stdout
    tarfile.open(fileobj=io.BytesIO(tar)).extractall(OLD)
    (OLD / "wmm_qp").rename(OLD / "wmm_qp_old")
    for p in (OLD / "wmm_qp_old").rglob("*.py"):
        s = p.read_text()
        p.write_text(
            s.replace("wmm_qp.", "wmm_qp_old.").replace(
                "from wmm_qp import", "from wmm_qp_old import"
            )
        )


extract_old()
sys.path.insert(0, str(OLD))
import wmm_qp_old.bench as old_bench
import wmm_qp_old.robot as old_robot
import wmm_qp_old.task as old_task
from wmm_qp.apps import bench
from wmm_qp.control.feae import FeaeConfig
from wmm_qp.robot import RobotModel
from wmm_qp.task import load_task

repl = dataclasses.replace
if len(sys.argv) > 1 and sys.argv[1] == "rtf":
    # bench.real_time_factor of each package on its own admittance_feae task, 1 kHz,
    # recording on and off, old and new alternately; the task's solver, then daqp-hier
    secs = float(sys.argv[2]) if len(sys.argv) > 2 else 6.0
    reps = int(sys.argv[3]) if len(sys.argv) > 3 else 2
    sides = []
    for ver, bmod, rmod, tmod in (
        ("old", old_bench, old_robot, old_task),
        ("new", bench, None, None),
    ):
        import wmm_qp.robot as nr, wmm_qp.task as nt

        rmod, tmod = rmod or nr, tmod or nt
        t = tmod.load_task(bmod.DEFAULT_TASK)
        sides.append((ver, bmod, t, rmod.RobotModel(t.robot_file)))
    runs = []
    load0 = os.getloadavg()
    for solver in (None, "daqp-hier"):
        for _ in range(reps):
            for rec in (True, False):
                for ver, bmod, t, rob in sides:
                    tt = t if solver is None else t.with_overrides(controller={"solver": solver})
                    r = bmod.real_time_factor(tt, secs, rec, rob)
                    r.update(version=ver, solver=tt.controller.solver)
                    runs.append(r)
    print(
        json.dumps(
            {"old_rev": REV, "seconds": secs, "loadavg": [load0, os.getloadavg()], "runs": runs},
            default=float,
        )
    )
    import statistics as stt

    print(
        f"old {REV} vs working tree, {secs} s at 1 kHz; load {load0} -> {os.getloadavg()}",
        file=sys.stderr,
    )
    for solver in sorted({r["solver"] for r in runs}):
        for rec in (True, False):

            def cell(key, solver=solver, rec=rec):
                return {
                    v: stt.median(
                        r[key]
                        for r in runs
                        if r["version"] == v and r["solver"] == solver and r["recording"] is rec
                    )
                    for v in ("old", "new")
                }

            med, loop = cell("rtf"), cell("rtf_loop")
            print(
                f"{solver:10s} recording {'on ' if rec else 'off'}  RTF old {med['old']:.2f} new {med['new']:.2f} new/old {med['new'] / med['old']:.2f}   tick loop old {loop['old']:.2f} new {loop['new']:.2f}",
                file=sys.stderr,
            )
    sys.exit(0)
ticks = int(sys.argv[1]) if len(sys.argv) > 1 else 2000


def build(ver, bmod, rmod, tmod, feae_cls):
    task = tmod.load_task(bmod.DEFAULT_TASK).with_overrides(
        control_dt_s=0.001, plant={"physics_dt_s": 0.001}
    )
    robot = rmod.RobotModel(task.robot_file)
    samples = bench.make_samples(
        RobotModel(load_task(bench.DEFAULT_TASK).robot_file), load_task(bench.DEFAULT_TASK), 32, 0
    )
    out = []
    for kind, s in (
        ("pinv", None),
        ("hqp", "daqp-hier"),
        ("hqp", "daqp"),
        ("hqp", "proxsuite"),
        ("wqp", "daqp-hier"),
    ):
        cfg = (
            repl(task.controller, kind=kind)
            if s is None
            else repl(task.controller, kind=kind, solver=s)
        )
        out.append(
            bmod.ClosedLoopTick(
                f"{ver}/{kind}" + (f"/{s}" if s else ""),
                "full_tick",
                task,
                robot,
                samples,
                cfg,
                task.feae,
            )
        )
    single = repl(task.controller, kind="wqp", torque_bound=False, solver="daqp-hier")
    out.append(
        bmod.SingleLevelWqp(
            f"{ver}/single/wqp/daqp-hier",
            "single_level",
            robot,
            samples,
            single,
            feae_cls(enabled=False),
            0.001,
        )
    )
    return out, robot, samples, task


import wmm_qp_old.feae as old_feae

old_c, _, _, _ = build("old", old_bench, old_robot, old_task, old_feae.FeaeConfig)
import wmm_qp.task as new_task
import wmm_qp.robot as new_robot

new_c, robot, samples, task = build("new", bench, new_robot, new_task, FeaeConfig)
mink = bench.MinkSolveIk(
    "mink/daqp",
    "single_level",
    robot,
    samples,
    "daqp",
    repl(task.controller, kind="wqp", torque_bound=False),
    0.001,
)
cands = [c for pair in zip(old_c, new_c) for c in pair] + [mink]
load0 = os.getloadavg()
bench.time_rounds(cands, 32, ticks, budget_s=60)
out = {"old_rev": REV, "ticks": ticks, "loadavg": [load0, os.getloadavg()]}
for c in cands:
    e = bench.stats_us(c.samples_ns)
    e.update(c.extra())
    if c.error:
        e["error"] = c.error
    out[c.name] = e
print(json.dumps(out))
print(f"old {REV} vs working tree; load {load0} -> {os.getloadavg()}", file=sys.stderr)
for c in new_c:
    n = c.name.split("/", 1)[1]
    o, w = out["old/" + n], out["new/" + n]
    print(
        f"{n:24s} old {o['median_us']:7.1f} new {w['median_us']:7.1f} new/old {w['median_us'] / o['median_us']:.3f}"
        f"  /mink {o['median_us'] / out['mink/daqp']['median_us']:.2f} -> {w['median_us'] / out['mink/daqp']['median_us']:.2f}"
        f"  p99 {o['p99_us']:.0f} -> {w['p99_us']:.0f}  {o.get('statuses')} -> {w.get('statuses')}",
        file=sys.stderr,
    )
print(f"mink/daqp {out['mink/daqp']['median_us']:.1f} us", file=sys.stderr)
