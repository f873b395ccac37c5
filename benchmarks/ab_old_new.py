# ruff: noqa  (a measurement script: kept compact)
"""A/B in one run: the observers, FEAE and direct QP backends of an old commit (OLD_REV,
default 86f85f7, loaded with git show) against the working tree's, on the bench's
candidates, interleaved by bench.time_rounds. Usage: python benchmarks/ab_old_new.py
[TICKS] > result.json (the table on stderr). See BENCHMARKS.md."""

import dataclasses
import json
import os
import subprocess
import sys
import types

REV = os.environ.get("OLD_REV", "86f85f7")


def old_src(path):
    return subprocess.run(
        ["git", "-C", "/work/main", "show", f"{REV}:{path}"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout


def load(name, src):
    mod = types.ModuleType(name)
    mod.__file__ = f"/tmp/{name}.py"
    sys.modules[name] = mod
    exec(compile(src, name, "exec"), mod.__dict__)
    return mod


old_feae = load("old_feae", old_src("wmm_qp/feae.py"))
old_obs_base = load("old_obs_base", old_src("wmm_qp/observers/base.py"))
old_ndob = load(
    "old_ndob",
    old_src("wmm_qp/observers/ndob.py").replace(
        "from wmm_qp.estimation.base import", "from old_obs_base import"
    ),
)
old_daqp = load("old_daqp", old_src("wmm_qp/qp/daqp_hierarchical.py"))
old_prox = load("old_prox", old_src("wmm_qp/qp/proxsuite_dense.py"))
from wmm_qp.apps import bench
from wmm_qp.control.feae import FeaeConfig
from wmm_qp.robot import RobotModel
from wmm_qp.task import load_task

ticks = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
task = load_task(bench.DEFAULT_TASK).with_overrides(
    control_dt_s=0.001, plant={"physics_dt_s": 0.001}
)
robot = RobotModel(task.robot_file)
samples = bench.make_samples(robot, task, 32, 0)
repl = dataclasses.replace


def make_old(c):
    """Swap the old FEAE, observer and daqp-hier into a candidate (before any probe)."""
    ctrl = c.controller
    f_old = old_feae.Feae(robot, ctrl.feae_cfg)
    ctrl.feae = f_old
    ctrl.configuration.feae_model = f_old
    if hasattr(c, "observer"):
        c.observer = old_ndob.Ndob(task.observer, robot, task.control_dt_s, c.observer.friction)
    if getattr(ctrl, "backend", None) is not None and ctrl.backend.name == "daqp-hier":
        ctrl.backend = old_daqp.DaqpHierarchicalBackend()
    if getattr(ctrl, "backend", None) is not None and ctrl.backend.name == "proxsuite-warm":
        ctrl.backend = old_prox.ProxsuiteDenseBackend()
    return c


class ProbedOld(bench.ProbedHqpTick):
    def __init__(self, *a, old=False, **k):
        bench.ClosedLoopTick.__init__(self, *a, **k)
        if old:
            make_old(self)
        self.install_probe()


cands = []
for ver in ("old", "new"):
    for kind, s in (
        ("pinv", None),
        ("hqp", "daqp-hier"),
        ("hqp", "daqp"),
        ("hqp", "proxsuite"),
        ("hqp", "proxsuite-warm"),
        ("wqp", "daqp-hier"),
        ("wqp", "proxsuite-warm"),
    ):
        cfg = (
            repl(task.controller, kind=kind)
            if s is None
            else repl(task.controller, kind=kind, solver=s)
        )
        c = bench.ClosedLoopTick(
            f"{ver}/{kind}" + (f"/{s}" if s else ""),
            "full_tick",
            task,
            robot,
            samples,
            cfg,
            task.feae,
        )
        cands.append(make_old(c) if ver == "old" else c)
    single = repl(task.controller, kind="wqp", torque_bound=False, solver="daqp-hier")
    c = bench.SingleLevelWqp(
        f"{ver}/single/wqp/daqp-hier",
        "single_level",
        robot,
        samples,
        single,
        FeaeConfig(enabled=False),
        0.001,
    )
    cands.append(make_old(c) if ver == "old" else c)
    cands.append(
        ProbedOld(
            f"{ver}/phases/hqp/daqp-hier",
            "phases",
            task,
            robot,
            samples,
            repl(task.controller, kind="hqp", solver="daqp-hier"),
            task.feae,
            old=(ver == "old"),
        )
    )
cands.append(
    bench.MinkSolveIk(
        "mink/daqp",
        "single_level",
        robot,
        samples,
        "daqp",
        repl(task.controller, kind="wqp", torque_bound=False),
        0.001,
    )
)
load0 = os.getloadavg()
bench.time_rounds(cands, 32, ticks, budget_s=60)
out = {"old_rev": REV, "ticks": ticks, "loadavg": [load0, os.getloadavg()]}
for c in cands:
    e = bench.stats_us(c.samples_ns)
    e.update({k: v for k, v in c.extra().items() if k != "phases"})
    if c.error:
        e["error"] = c.error
    if hasattr(c, "phase_ns"):
        e["phases"] = {k: bench.stats_us(v)["median_us"] for k, v in c.phase_ns.items()}
    out[c.name] = e
print(json.dumps(out))
names = sorted({c.name.split("/", 1)[1] for c in cands if c.name.startswith("new/")})
print(f"load {load0} -> {os.getloadavg()}", file=sys.stderr)
for n in names:
    o, w = out["old/" + n], out["new/" + n]
    print(
        f"{n:28s} old {o['median_us']:8.1f} new {w['median_us']:8.1f} ratio {w['median_us'] / o['median_us']:.3f}  p99 {o['p99_us']:.0f} -> {w['p99_us']:.0f}  max {o['max_us']:.0f} -> {w['max_us']:.0f}  {o.get('statuses')} -> {w.get('statuses')}",
        file=sys.stderr,
    )
print(f"mink/daqp {out['mink/daqp']['median_us']:.1f}", file=sys.stderr)
for ver in ("old", "new"):
    print(
        ver,
        {k: round(v, 1) for k, v in out[f"{ver}/phases/hqp/daqp-hier"]["phases"].items()},
        file=sys.stderr,
    )
