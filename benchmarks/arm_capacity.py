"""The largest downward load the arm carries at the handle within its torque limits.

For an arm configuration q_m the static torque under a load F down at the handle is
tau(F) = g(q_m) + J_m(q_m)^T [0, 0, F] (the force on the robot is -F along z), linear
in F, so the largest F with |tau_i| <= tau_lim_i on every joint is a minimum over the
joints. This searches the arm's joints (within their limits; the base where the
configuration has it) for the largest such F with the handle at the configuration's
height and tilt (its yaw and its place in the plane are free: the base turns and moves
under it), by SLSQP from random starts about the configuration.

    python benchmarks/arm_capacity.py [--configuration q_feae] [--starts 40] [--seed 0]
"""

import argparse

import numpy as np
from scipy.optimize import minimize

from wmm_qp.robot import RobotModel


def capacity_n(robot: RobotModel, q: np.ndarray) -> float:
    """The largest load (N, down at the handle) q carries within tau_lim (-1: none)."""
    nb = robot.n_base
    tau_lim = np.asarray(robot.params.tau_lim_nm, dtype=float)
    g = robot.gravity(q[nb:])
    a = robot.arm_jacobian(q)[:3].T @ np.array([0.0, 0.0, 1.0])
    lo, hi = 0.0, np.inf
    for g_i, a_i, t_i in zip(g, a, tau_lim, strict=True):
        if abs(a_i) < 1e-12:
            if abs(g_i) > t_i:
                return -1.0
            continue
        b1, b2 = (-t_i - g_i) / a_i, (t_i - g_i) / a_i
        lo, hi = max(lo, min(b1, b2)), min(hi, max(b1, b2))
    return hi if hi >= lo else -1.0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--configuration", default="q_feae")
    p.add_argument("--starts", type=int, default=40)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    robot = RobotModel()
    nb = robot.n_base
    q = np.asarray(robot.params.configuration(args.configuration), dtype=float)
    x0, R0 = robot.fk(q)
    lo = np.where(np.isfinite(robot.q_lower[nb:]), robot.q_lower[nb:], -np.pi)
    hi = np.where(np.isfinite(robot.q_upper[nb:]), robot.q_upper[nb:], np.pi)

    def full(q_m):
        return np.concatenate([q[:nb], q_m])

    constraints = [
        {"type": "eq", "fun": lambda q_m: robot.fk(full(q_m))[0][2] - x0[2]},
        {"type": "eq", "fun": lambda q_m: (robot.fk(full(q_m))[1][:, 2] - R0[:, 2])[:2]},
    ]
    rng = np.random.default_rng(args.seed)
    best, best_q = capacity_n(robot, q), q[nb:]
    for _ in range(args.starts):
        start = np.clip(q[nb:] + rng.normal(0.0, 0.5, robot.n_arm), lo, hi)
        res = minimize(lambda q_m: -capacity_n(robot, full(q_m)), start, method="SLSQP",
                       bounds=list(zip(lo, hi, strict=True)), constraints=constraints,
                       options={"maxiter": 300})  # fmt: skip
        feasible = all(abs(np.atleast_1d(c["fun"](res.x))).max() < 1e-6 for c in constraints)
        if feasible and capacity_n(robot, full(res.x)) > best:
            best, best_q = capacity_n(robot, full(res.x)), res.x
    print(f"{args.configuration}: carries {capacity_n(robot, q):.1f} N down at the handle"
          f" (height {x0[2]:.3f} m)")  # fmt: skip
    print(f"best of {args.starts} starts at that height and tilt: {best:.1f} N,"
          f" q_m = {np.round(best_q, 3).tolist()}")  # fmt: skip


if __name__ == "__main__":
    main()
