# ruff: noqa  (a measurement script: kept compact)
"""A/B of single parts, old commit's package (OLD_REV, extracted as in ab_tick.py) against
the working tree, interleaved in one process: the plant's read + step + truth at 1 kHz
physics (admittance_feae's plant: forces, friction, jitter), ForceObserver.update on the
bench's samples, and Bounds.active + len at the bench's 32 samples. Medians of batches.

    OLD_REV=<commit> python benchmarks/ab_parts.py          (see BENCHMARKS.md)"""

import dataclasses, os, pathlib, subprocess, sys, tarfile, io, time, timeit
import numpy as np

REV = os.environ.get("OLD_REV", "420a2a4")
ROOT = pathlib.Path(__file__).resolve().parent.parent
OLD = pathlib.Path(f"/tmp/wmm_ab_{REV}")
if not (OLD / "wmm_qp_old").exists():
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
sys.path.insert(0, str(OLD))
import wmm_qp_old.bench as ob, wmm_qp_old.robot as orob, wmm_qp_old.task as ot, wmm_qp_old.plant as op
import wmm_qp.apps.bench as nb, wmm_qp.robot as nrob, wmm_qp.task as nt, wmm_qp.sim as np_

sides = []
for B, R, T, P in ((ob, orob, ot, op), (nb, nrob, nt, np_)):
    task = T.load_task(B.DEFAULT_TASK).with_overrides(
        control_dt_s=0.001, plant={"physics_dt_s": 0.001}
    )
    robot = R.RobotModel(task.robot_file)
    samples = B.make_samples(robot, task, 32, 0)
    cfg = dataclasses.replace(task.controller, kind="hqp", solver="daqp-hier")
    c = B.ClosedLoopTick("x", "f", task, robot, samples, cfg, task.feae)
    for k in range(64):
        c.run(k % 32)
    plant = P.make_plant(task, robot=robot)
    u = np.zeros(11)
    u[4:] = 0.01
    u[:4] = 0.3
    plant.command(u)
    sides.append((c, samples, plant))


def ab(name, fn, rounds=30):
    res = [[], []]
    for _ in range(rounds):
        for k in (0, 1):
            res[k].append(fn(k))
    o, n = np.median(res[0]), np.median(res[1])
    print(f"{name:34s} old {o:7.1f} us  new {n:7.1f} us  new/old {n / o:.3f}")


def plant_run(k, n=300):
    p = sides[k][2]
    t0 = time.perf_counter()
    for _ in range(n):
        p.read()
        p.step()
        p.truth()
    return (time.perf_counter() - t0) / n * 1e6


clock = [0.0, 0.0]


def observer_run(k, n=300):
    c, samples, _ = sides[k]
    reads = []
    for i in range(n):
        s = samples[i % 32]
        clock[k] += 0.001
        reads.append(c._reading(clock[k], s.q, s.dq, s.tau_m_nm))
    t0 = time.perf_counter()
    for r in reads:
        c.observer.update(r)
    return (time.perf_counter() - t0) / n * 1e6


def active_run(k):
    c, samples, _ = sides[k]
    ctrl, tot = c.controller, 0.0
    for i in range(32):
        s = samples[i]
        out = ctrl.step(s.q, c.reference.twist(s.q, s.x_d_m, s.dx_d_m_s), c.f_adm[i])
        b, dq = ctrl.last_bounds, out.dq
        tot += min(timeit.repeat(lambda: len(ctrl._active(dq, b)), number=200, repeat=3)) / 200
    return tot / 32 * 1e6


print(f"old {REV} vs working tree; load {os.getloadavg()}")
ab("plant read+step+truth", plant_run)
ab("ForceObserver.update", observer_run)
ab("Bounds.active + len (32 samples)", active_run, rounds=5)
