# ruff: noqa: E402 - a measurement script: the old package is put on the path first
"""The loop's control tick of an old commit against the working tree's, in one process.

Both pipelines run the same task closed loop (their own MuJoCo plants) and tick
alternately in blocks of 50, in a random order per block, so that the machine's drift hits
both alike; the ratio new/old is taken block by block (paired) and its median reported,
with mink's ``solve_ik`` on the same configurations timed in the same blocks as the
common yardstick (old/mink and new/mink). Also each side's p99 and its ticks over 1 ms and
over 0.5 ms (the first tick left out), from the same interleaved blocks.

    python benchmarks/ab_commits.py OLD_REV [SOLVER] [TASK] [SECONDS] > ab.json

The old commit's package is taken with ``git archive`` into a temporary folder as
``wmm_qp_old``. SOLVER "pinv" runs the pseudoinverse, "task" each side's own task-file
backend (the old and the new default); TASK is a file name in tasks/.
"""

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
REV = sys.argv[1] if len(sys.argv) > 1 else "HEAD"
SOLVER = sys.argv[2] if len(sys.argv) > 2 else "daqp-hier"
TASK = sys.argv[3] if len(sys.argv) > 3 else "admittance_feae.toml"
SECONDS = float(sys.argv[4]) if len(sys.argv) > 4 else 4.0
BLOCK = 50

tmp = Path(tempfile.mkdtemp(prefix="wmm_ab_"))
archive = subprocess.run(
    ["git", "-C", str(ROOT), "archive", REV, "wmm_qp", "robots", "tasks"],
    capture_output=True,
    check=True,
).stdout
subprocess.run(["tar", "-x", "-C", str(tmp)], input=archive, check=True)
(tmp / "wmm_qp").rename(tmp / "wmm_qp_old")
for path in (tmp / "wmm_qp_old").rglob("*.py"):
    path.write_text(path.read_text().replace("wmm_qp", "wmm_qp_old"))
sys.path.insert(0, str(tmp))

from wmm_qp.records.runlog import RunLog
from wmm_qp.robot import RobotModel
from wmm_qp.runtime.pipeline import Pipeline
from wmm_qp.runtime.simulation import Simulation
from wmm_qp.task import load_task


def old_parts():
    """(pipeline class, RunLog, load_task, RobotModel) of the old package, either layout."""
    try:
        from wmm_qp_old.records.runlog import RunLog as OldLog
        from wmm_qp_old.robot import RobotModel as OldRobot
        from wmm_qp_old.runtime.pipeline import Pipeline as OldPipe
    except ImportError:
        from wmm_qp_old.loop import _Pipeline as OldPipe
        from wmm_qp_old.robot import RobotModel as OldRobot
        from wmm_qp_old.runlog import RunLog as OldLog
    from wmm_qp_old.task import load_task as old_load

    return OldPipe, OldLog, old_load, OldRobot


def overrides() -> dict:
    ctl = {"kind": "pinv"} if SOLVER == "pinv" else {"solver": SOLVER}
    if SOLVER == "task":
        ctl = {}
    return {
        "duration_s": SECONDS,
        "control_dt_s": 0.001,
        "plant": {"physics_dt_s": 0.001},
        "controller": ctl,
    }


def mink_tick(robot):
    """mink's solve_ik at a configuration (FrameTask 1 cm off, posture, limits)."""
    import mink

    model = robot.mj_model
    conf = mink.Configuration(model, robot.q0.copy())
    frame = mink.FrameTask(
        robot.params.ee_frame, "body", position_cost=1.0, orientation_cost=1.0, gain=0.01
    )
    posture = mink.PostureTask(model, cost=0.01)
    limits = [mink.ConfigurationLimit(model, gain=0.5, min_distance_from_limits=0.08)]

    def tick(q):
        conf.update(q)
        x, R = robot.fk(q)
        target = mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(R), x + 0.01)
        frame.set_target(target)
        posture.set_target(q)
        try:
            mink.solve_ik(conf, [frame, posture], 0.001, "daqp", limits=limits)
        except mink.NoSolutionFound:
            pass

    return tick


def main() -> None:
    OldPipe, OldLog, old_load, OldRobot = old_parts()
    t_old = old_load(str(tmp / "tasks" / TASK)).with_overrides(**overrides())
    t_new = load_task(ROOT / "tasks" / TASK).with_overrides(**overrides())
    robot = RobotModel(t_new.robot_file)
    old, new = OldPipe(t_old, OldRobot(t_old.robot_file)), Simulation(Pipeline(t_new, robot))
    log_old, log_new = OldLog(capacity=t_old.n_ticks, meta={}), RunLog(capacity=t_new.n_ticks)
    mink = mink_tick(robot)
    rng = np.random.default_rng(0)
    n = t_new.n_ticks
    mink_us = np.zeros(n)
    ratios, over_mink = [], {"old": [], "new": []}
    for i0 in range(0, n, BLOCK):
        i1 = min(n, i0 + BLOCK)
        for k in rng.permutation(3):
            if k == 0:
                for i in range(i0, i1):
                    old.tick(i, log_old)
            elif k == 1:
                for i in range(i0, i1):
                    new.tick(i, log_new)
            else:
                for i in range(i0, i1):
                    q = log_new.data["q_meas"][i] if i < log_new.n else robot.q0
                    t0 = time.perf_counter_ns()
                    mink(q)
                    mink_us[i] = (time.perf_counter_ns() - t0) / 1e3
        a = np.median(log_old.data["tick_time_us"][i0:i1])
        b = np.median(log_new.data["tick_time_us"][i0:i1])
        m = np.median(mink_us[i0:i1])
        ratios.append(b / a)
        over_mink["old"].append(a / m)
        over_mink["new"].append(b / m)
    q = np.percentile(ratios, [25, 50, 75])
    out = {
        "old_rev": REV,
        "solver": SOLVER,
        "task": TASK,
        "ticks": n,
        "blocks": len(ratios),
        "old_median_us": float(np.median(log_old.data["tick_time_us"][:n])),
        "new_median_us": float(np.median(log_new.data["tick_time_us"][:n])),
        "mink_median_us": float(np.median(mink_us)),
        "new_over_old": {"median": float(q[1]), "p25": float(q[0]), "p75": float(q[2])},
        "old_over_mink": float(np.median(over_mink["old"])),
        "new_over_mink": float(np.median(over_mink["new"])),
    }
    for side, log in (("old", log_old), ("new", log_new)):  # the tails, from the same blocks
        ticks = log.data["tick_time_us"][1:n]  # the first tick apart (cold for both)
        out[f"{side}_p99_us"] = float(np.percentile(ticks, 99))
        out[f"{side}_over_1ms"] = int(np.count_nonzero(ticks > 1000.0))
        out[f"{side}_over_500us"] = int(np.count_nonzero(ticks > 500.0))
    print(json.dumps(out))
    print(
        f"{SOLVER} {TASK} {n} ticks: new/old {q[1]:.3f} (IQR {q[0]:.3f}-{q[2]:.3f}), "
        f"old/mink {out['old_over_mink']:.2f}, new/mink {out['new_over_mink']:.2f}; "
        f"ticks over 1 ms old {out['old_over_1ms']}, new {out['new_over_1ms']}",
        file=sys.stderr,
    )


main()
