"""``wmm-qp live`` driven from a script: a mouse drag of the handle (MuJoCo's perturbation,
the same path as the viewer's) on tasks/live.toml, recorded, and a figure of the scripted
mouse force, the observer's estimate, and the handle's speed against F/B_d.

    python examples/live_scripted_drag.py [OUT.png] [RUN.rrd]
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from wmm_qp.apps.live import run_live, scripted_drag  # noqa: E402
from wmm_qp.paths import TASKS_DIR  # noqa: E402
from wmm_qp.robot import RobotModel  # noqa: E402
from wmm_qp.task import load_task  # noqa: E402

OUT = Path(sys.argv[1] if len(sys.argv) > 1 else "live_scripted_drag.png")
RRD = Path(sys.argv[2] if len(sys.argv) > 2 else "live_scripted_drag.rrd")
# a 6 cm drag in +x for 6 s, then one in +y (after the observer's 1 s tare)
DRAGS = [(2.0, 8.0, (0.06, 0.0, 0.0)), (10.0, 16.0, (0.0, 0.06, 0.0))]

task = load_task(TASKS_DIR / "live.toml").with_overrides(duration_s=18.0)
robot = RobotModel(task.robot_file)
drag = scripted_drag(robot.mj_model, robot.params.handle_body, DRAGS)
result = run_live(task, perturb_of=drag, rrd=RRD, overwrite=True, speed=None, robot=robot)
log = result.log
t, f_true, f_est = log["t_s"], log["f_true_world_n"], log["f_est_world_n"]
v = np.gradient(log["x_ee_m"], t, axis=0)
f_b = log["f_adm_world_n"] / np.asarray(task.admittance.B_d)

fig, axes = plt.subplots(2, 2, sharex=True, figsize=(11, 6), constrained_layout=True)
for c, (i, a) in enumerate(((0, "x"), (1, "y"))):
    ax = axes[0, c]
    ax.plot(t, f_est[:, i], color="#f08c14", lw=1.0, label="estimate (NDOB)")
    ax.plot(t, f_true[:, i], color="#1f9fd6", lw=1.8, label="mouse force (mjv_applyPerturbForce)")
    ax.set_ylabel(f"$F_{a}$ (N)")
    ax.set_title(f"scripted drag: force in {a}")
    ax = axes[1, c]
    ax.plot(t, v[:, i] * 100, color="#2ca02c", lw=1.6, label=f"handle $v_{a}$")
    ax.plot(t, f_b[:, i] * 100, color="#222222", lw=1.0, ls="--", label=f"$F_{a}/B_d$")
    ax.set_ylabel(f"$v_{a}$ (cm/s)")
    ax.set_xlabel("time (s)")
    for ax in axes[:, c]:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
fig.savefig(OUT, dpi=110)
print(f"{OUT} and {result.rrd_path}")
