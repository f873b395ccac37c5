"""FEAE reconfiguration (paper sec. 4.2) on the kinematic model alone.

From q0, with no external force, the controller holds the end effector (eq. 3: position
at x0 with K_x, orientation at R0 with K_rot) while FEAE climbs H; q += dq dt, no plant.

    python -m wmm_qp.experiments.feae_reconfiguration [TASK.toml] [--controller pinv|hqp|wqp]
        [--solver NAME] [--duration S] [--json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from wmm_qp.control.controllers import make_controller
from wmm_qp.control.feae import Feae
from wmm_qp.control.reference import EndEffectorReference
from wmm_qp.robot import N_BASE, RobotModel
from wmm_qp.task import Task, as_task

TASK_PATH = Path(__file__).resolve().parents[2] / "tasks" / "feae_reconfiguration.toml"


def run_feae_reconfiguration(
    task: Task | str | Path | None = None,
    controller: str | None = None,
    solver: str | None = None,
    duration_s: float | None = None,
    robot: RobotModel | None = None,
    keep_trajectory: bool = False,
) -> dict:
    """Run the experiment and return its metrics (JSON-ready; see the keys below).

    feae_h_start/end: H (eq. 29); tau_w_norm_start/end: ||W_tau g(q)|| of the robot model
    (handle included, Nm), tau_w_norm_arm_start/end: the same for the bare arm (the
    gravity FEAE sees); ee_drift_max_m: max ||x - x0||; ee_rot_drift_max_rad;
    joint_limit_violations: ticks with a joint outside its position limits;
    min_joint_limit_margin_rad: per limited joint, the closest approach to a limit;
    statuses: tick counts per controller status; tick_time_median_us / p99_us;
    q_final: the last configuration (10).
    """
    task = as_task(task, TASK_PATH)
    overrides = {}
    if controller is not None:
        overrides["kind"] = controller
    if solver is not None:
        overrides["solver"] = solver
    cfg = dataclasses.replace(task.controller, **overrides)
    robot = robot or RobotModel(task.robot_file)
    dt = task.control_dt_s
    n_ticks = int(round((duration_s or task.duration_s) / dt))
    ctrl = make_controller(cfg, task.feae, robot, dt)
    ref = EndEffectorReference(robot, cfg.K_x, cfg.K_rot)
    feae_arm = Feae(robot, dataclasses.replace(task.feae, include_handle_weight=False))
    q = np.array(task.q0, dtype=float)
    ref.reset(q)
    x0, R0 = ref.x_d_m.copy(), ref.R_d.copy()
    w_tau = np.asarray(robot.params.w_tau)
    f_zero = np.zeros(3)
    limited = np.isfinite(robot.q_lower)
    names = list(robot.params.base_joints) + list(robot.params.arm_joints)
    margin = np.full(robot.nq, np.inf)
    drift = rot_drift = 0.0
    violations = 0
    times = np.zeros(n_ticks)
    h_series = np.zeros(n_ticks + 1)
    h_series[0] = feae_arm.value(q)
    traj = [q.copy()] if keep_trajectory else None

    def tau_w(qq: np.ndarray) -> float:
        return float(np.linalg.norm(w_tau * robot.gravity(qq[N_BASE:])))

    tau_start, tau_arm_start = tau_w(q), feae_arm.gravity_torque_norm(q)
    for k in range(n_ticks):
        out = ctrl.step(q, ref.twist(q), f_zero)
        times[k] = out.solve_time_s
        q = q + out.dq * dt
        x, R = robot.fk(q)
        drift = max(drift, float(np.linalg.norm(x - x0)))
        rot_drift = max(rot_drift, float(np.linalg.norm(pin.log3(R0.T @ R))))
        to_limit = np.minimum(q - robot.q_lower, robot.q_upper - q)
        margin = np.minimum(margin, to_limit)
        violations += int(np.any(to_limit[limited] < 0))
        h_series[k + 1] = feae_arm.value(q) if (k + 1) % 10 == 0 or k + 1 == n_ticks else np.nan
        if traj is not None:
            traj.append(q.copy())
    result = {
        "task": task.name,
        "controller": cfg.kind,
        "solver": None if cfg.kind == "pinv" else cfg.solver,
        "duration_s": n_ticks * dt,
        "feae_h_start": float(h_series[0]),
        "feae_h_end": float(feae_arm.value(q)),
        "feae_h_max": float(np.nanmax(h_series)),
        "tau_w_norm_start": tau_start,
        "tau_w_norm_end": tau_w(q),
        "tau_w_norm_arm_start": tau_arm_start,
        "tau_w_norm_arm_end": feae_arm.gravity_torque_norm(q),
        "ee_drift_max_m": drift,
        "ee_rot_drift_max_rad": rot_drift,
        "joint_limit_violations": violations,
        "min_joint_limit_margin_rad": {
            names[i]: float(margin[i]) for i in range(robot.nq) if limited[i]
        },
        "statuses": dict(ctrl.counts),
        "tick_time_median_us": float(np.median(times) * 1e6),
        "tick_time_p99_us": float(np.percentile(times, 99) * 1e6),
        "q_final": [float(v) for v in q],
    }
    if traj is not None:
        result["trajectory"] = np.array(traj)
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task", nargs="?", default=str(TASK_PATH))
    parser.add_argument("--controller", choices=("pinv", "hqp", "wqp"))
    parser.add_argument("--solver")
    parser.add_argument("--duration", type=float)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    res = run_feae_reconfiguration(args.task, args.controller, args.solver, args.duration)
    if args.json:
        print(json.dumps(res))
    else:
        for key, value in res.items():
            print(f"{key:28s} {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
