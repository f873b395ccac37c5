# ruff: noqa  (a measurement script: kept compact)
"""Side by side: the hqp/daqp-hier full tick with FEAE's gradient every tick and every 10th (bench.ClosedLoopTick, bench.time_rounds). Usage: python benchmarks/ab_feae_rate.py (see BENCHMARKS.md, session 2)."""

import dataclasses, os
from wmm_qp.apps import bench
from wmm_qp.robot import RobotModel
from wmm_qp.task import load_task

task = load_task(bench.DEFAULT_TASK).with_overrides(
    control_dt_s=0.001, plant={"physics_dt_s": 0.001}
)
robot = RobotModel(task.robot_file)
samples = bench.make_samples(robot, task, 32, 0)
cfg = dataclasses.replace(task.controller, kind="hqp", solver="daqp-hier")
cands = [
    bench.ClosedLoopTick(
        f"hqp/daqp-hier/gradient_every={n}",
        "full_tick",
        task,
        robot,
        samples,
        cfg,
        dataclasses.replace(task.feae, gradient_every=n),
    )
    for n in (1, 10)
]
bench.time_rounds(cands, 32, 3000, budget_s=60)
m = [bench.stats_us(c.samples_ns)["median_us"] for c in cands]
print(
    os.getloadavg(),
    [round(x, 1) for x in m],
    "ratio",
    round(m[1] / m[0], 3),
    [c.statuses for c in cands],
)
