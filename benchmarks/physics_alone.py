"""What the physics alone costs against the whole closed loop, at 1 kHz, in one run.

The task at 1 kHz control and physics (as ``ab_runs.py`` runs it); in rounds, alternately:
``mj_step`` of the MuJoCo plant's own model alone (a copy of its model and data at q0,
nothing else), the plant's ``step`` (servo, drive, forces around one ``mj_step`` per
tick) under a zero command, and the closed loop (``run_task``, recording on to a temporary
``.rrd``). Printed: each one's wall time per second of simulated time (medians over the
rounds) and its share of the closed loop's.

    python benchmarks/physics_alone.py [TASK] [SECONDS] [ROUNDS]
"""

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from wmm_qp.robot import RobotModel
from wmm_qp.runtime.run import run_task
from wmm_qp.sim import make_plant
from wmm_qp.task import load_task

ROOT = Path(__file__).resolve().parent.parent
TASK = sys.argv[1] if len(sys.argv) > 1 else "admittance_feae.toml"
SECONDS = float(sys.argv[2]) if len(sys.argv) > 2 else 4.0
ROUNDS = int(sys.argv[3]) if len(sys.argv) > 3 else 3
DT_S = 0.001

task = load_task(ROOT / "tasks" / TASK).with_overrides(
    duration_s=SECONDS, control_dt_s=DT_S, plant={"physics_dt_s": DT_S}
)
robot = RobotModel(task.robot_file)
n = task.n_ticks


def mj_step_alone() -> float:
    plant = make_plant(task, robot=robot)
    model, data = plant.model, mujoco.MjData(plant.model)
    data.qpos[:] = task.q0
    mujoco.mj_forward(model, data)
    t0 = time.perf_counter()
    for _ in range(n * plant.substeps):
        mujoco.mj_step(model, data)
    return time.perf_counter() - t0


def plant_step() -> float:
    plant = make_plant(task, robot=robot)
    plant.command(np.zeros(robot.n_wheels + robot.n_arm))
    t0 = time.perf_counter()
    for _ in range(n):
        plant.step()
    return time.perf_counter() - t0


def closed_loop() -> float:
    rrd = Path(tempfile.mkdtemp(prefix="wmm_physics_")) / "run.rrd"
    t0 = time.perf_counter()
    run_task(task, rrd_path=rrd)
    wall = time.perf_counter() - t0
    rrd.unlink()
    return wall


parts = {"mj_step alone": mj_step_alone, "plant step": plant_step, "closed loop": closed_loop}
closed_loop()  # warm: the kernels loaded, the caches filled
walls: dict[str, list[float]] = {k: [] for k in parts}
for _ in range(ROUNDS):
    for name, f in parts.items():
        walls[name].append(f() / SECONDS)
loop = statistics.median(walls["closed loop"])
out = {
    name: {"wall_s_per_sim_s": round(statistics.median(w), 4),
           "share_of_closed_loop": round(statistics.median(w) / loop, 4)}
    for name, w in walls.items()
}  # fmt: skip
print(json.dumps({"task": TASK, "seconds": SECONDS, "rounds": ROUNDS, "parts": out}))
