# ruff: noqa: E402 - a measurement script: the old package is put on the path first
"""The tick's parts that the fast paths replaced, old commit against the working tree, in
one process: FEAE's evaluation, the static torque derivative, the acceleration-torque
box, the mecanum wheel matrix, the plant's physics step, on 200 random configurations.

Old and new alternate in batches of 200 calls (the order swapped every batch); printed per
part: the medians, the paired new/old median (and quartiles), and the fastest batch of
each side (on a loaded machine the closest to the unloaded cost) with its ratio.

    python benchmarks/ab_parts.py OLD_REV [BATCHES]
"""

import sys
import time
import types

import numpy as np
from old_tree import ROOT, old_tree

REV = sys.argv[1] if len(sys.argv) > 1 else "HEAD"
BATCHES = int(sys.argv[2]) if len(sys.argv) > 2 else 60
tmp = old_tree(REV, "wmm_ab_parts_")
(tmp / "wmm_qp").rename(tmp / "wmm_qp_old")
for path in (tmp / "wmm_qp_old").rglob("*.py"):
    path.write_text(path.read_text().replace("wmm_qp", "wmm_qp_old"))
sys.path.insert(0, str(tmp))

import wmm_qp_old.control.feae as old_feae
import wmm_qp_old.control.state as old_state
from wmm_qp_old.control.constraints import AccelerationTorqueLimit as OldAccel
from wmm_qp_old.robot import RobotModel as OldRobotModel
from wmm_qp_old.sim import MujocoPlant as OldPlant

import wmm_qp.control.configuration as new_state
import wmm_qp.control.feae as new_feae
from wmm_qp.control.constraints import AccelerationTorqueLimit as NewAccel
from wmm_qp.robot import RobotModel
from wmm_qp.sim import MujocoPlant

robot_file = ROOT / "robots" / "wmm_gen3.toml"
new, old = RobotModel(robot_file), OldRobotModel(robot_file)
rng = np.random.default_rng(0)
qs = [new.q0 + np.r_[rng.normal(0, 0.1, 3), rng.normal(0, 0.2, 7)] for _ in range(200)]
fs = [rng.normal(0, 20, 3) for _ in qs]
kin_new, kin_old = new_state.Kinematics(new), old_state.Kinematics(old)
placements = [kin_new.jacobian(q, kin_new.frame_id) for q in qs]
feae_new, feae_old = new_feae.Feae(new), old_feae.Feae(old)
accel_new, accel_old = NewAccel(new, NewAccel.Options(margin=0.8)), OldAccel(old, margin=0.8)
states = [
    types.SimpleNamespace(dq_prev=dq, dq=dq, tau_servo_nm=rng.normal(0, 20, 7))
    for dq in (rng.normal(0, 0.3, 10) for _ in qs)
]
plant_new, plant_old = MujocoPlant(new, new.q0), OldPlant(old, old.q0)
# wheel and joint commands, a few of them saturating the servo
us = [np.r_[rng.normal(0, 3, 4), rng.normal(0, 0.3 if k % 10 else 3.0, 7)] for k in range(200)]


def plant_step(plant, k):
    plant.command(us[k])
    plant._physics_step()


parts = {
    "Feae.evaluate": (
        lambda k: feae_old.evaluate(qs[k], jacobian=placements[k][0]),
        lambda k: feae_new.evaluate(qs[k], jacobian=placements[k][0]),
    ),
    "Kinematics.static_torque_derivative": (
        lambda k: kin_old.static_torque_derivative(qs[k], fs[k], *placements[k]),
        lambda k: kin_new.static_torque_derivative(qs[k], fs[k], *placements[k]),
    ),
    "AccelerationTorqueLimit.compute": (
        lambda k: accel_old.compute(states[k]),
        lambda k: accel_new.compute(states[k], 0.01),
    ),
    "MujocoPlant._physics_step": (
        lambda k: plant_step(plant_old, k),
        lambda k: plant_step(plant_new, k),
    ),
    "MecanumBase.wheel_matrix": (
        lambda k: old.base.wheel_matrix(qs[k][2]),
        lambda k: new.base.wheel_matrix(qs[k][2]),
    ),
}
clock = time.perf_counter_ns
for name, (f_old, f_new) in parts.items():
    for k in range(len(qs)):  # warm: compiled code loaded, caches filled
        f_old(k), f_new(k)
    t_old, t_new, ratios = [], [], []
    for b in range(BATCHES):
        t = {}
        for label, f in (("old", f_old), ("new", f_new))[:: 1 if b % 2 else -1]:
            t0 = clock()
            for k in range(len(qs)):
                f(k)
            t[label] = (clock() - t0) / len(qs) / 1e3
        t_old.append(t["old"])
        t_new.append(t["new"])
        ratios.append(t["new"] / t["old"])
    q25, q50, q75 = np.percentile(ratios, [25, 50, 75])
    print(
        f"{name:36s} median old {np.median(t_old):7.2f} new {np.median(t_new):7.2f} us, "
        f"paired new/old {q50:.2f} ({q25:.2f}-{q75:.2f}); fastest batch old "
        f"{min(t_old):6.2f} new {min(t_new):6.2f} us, {min(t_new) / min(t_old):.2f}"
    )
