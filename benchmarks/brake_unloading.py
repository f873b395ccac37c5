"""Does the braking command load a torque row that q already breaks?

    python benchmarks/brake_unloading.py [--n 3000] [--seed 0]

Random states: joints within their limits, up to 40 N in any direction, a fast previous
command (base up to 0.5 m/s and 1 rad/s, arm joints up to 1 rad/s), on the hqp of
tasks/admittance_feae.toml. For the states where q breaks a torque row: how many the
plain slow-down along the previous command (t* d_ref) loads further, how many the
braking command does, and the worst load (Nm per tick, the linearised row).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=3000)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    from wmm_qp.robot import RobotModel
    from wmm_qp.testing import make, random_configuration

    robot = RobotModel()
    ctrl = make(
        "hqp",
        robot=robot,
        feae={"enabled": True, "k_N": 5.0},
        stack={"feae": {"arm_velocity_weight": 100.0}},
    )
    rng = np.random.default_rng(a.seed)
    broken = 0
    loaded = {"along d_ref": [0, 0.0], "brake": [0, 0.0]}
    for _ in range(a.n):
        q = random_configuration(robot, rng)
        direction = rng.normal(size=3)
        f = rng.uniform(0.0, 40.0) * direction / np.linalg.norm(direction)
        ctrl.reset(rng.uniform(-1.0, 1.0, size=robot.nq) * np.r_[0.5, 0.5, np.ones(8)])
        b = ctrl.assembler.assemble(ctrl.configuration_at(q, np.zeros(6), f), ctrl.dt_s)
        if not b.violated.size:
            continue
        broken += 1
        for name, dq in (("along d_ref", b.slow_down()), ("brake", b.braking_command())):
            load = float(np.max(b.G[b.violated] @ dq))
            if load > 1e-9:
                loaded[name][0] += 1
                loaded[name][1] = max(loaded[name][1], load)
    print(f"{a.n} states, {broken} with a torque row broken at q")
    for name, (count, worst) in loaded.items():
        print(f"  {name:>12}: loads it further in {count}, worst {worst:.4f} Nm per tick")
    return 0


if __name__ == "__main__":
    sys.exit(main())
