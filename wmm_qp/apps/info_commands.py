"""``wmm-qp kinematics`` and ``wmm-qp solvers``: the robot model at a configuration, and
the installed QP backends."""

from __future__ import annotations

import argparse
import json

import numpy as np

from wmm_qp.apps.session import EXIT_OK
from wmm_qp.errors import WmmError


def cmd_kinematics(args: argparse.Namespace) -> int:
    """``wmm-qp kinematics``: forward kinematics, gravity and the wheel Jacobian's rank."""

    from wmm_qp.robot import load_robot

    robot = load_robot(args.robot)
    q = robot.q0 if args.q is None else np.asarray(args.q, dtype=float)
    if q.shape != (robot.nq,):
        raise WmmError(f"--q needs {robot.nq} numbers, got {q.size}")
    p, R = robot.fk(q)
    out = {
        "q": q.tolist(),
        "ee_position_world_m": p.tolist(),
        "ee_rotation_world": R.tolist(),
        "gravity_arm_nm": robot.gravity(q[3:]).tolist(),
        "handle_mass_kg": robot.handle_mass_kg(),
        "J_u_rank": int(np.linalg.matrix_rank(robot.wheel_jacobian(q))),
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(f"robot          {robot.params.path}")
        print(f"q              {np.array2string(q, precision=4)}")
        print(f"ee position    {np.array2string(p, precision=4)} m (world)")
        print(f"gravity (arm)  {np.array2string(robot.gravity(q[3:]), precision=2)} Nm")
        print(f"handle mass    {out['handle_mass_kg']:.3f} kg")
        print(f"rank J_u       {out['J_u_rank']} (6 x 11)")
    return EXIT_OK


def add_kinematics_args(p: argparse.ArgumentParser) -> None:
    """Arguments of ``wmm-qp kinematics``."""

    from wmm_qp.paths import DEFAULT_ROBOT

    p.add_argument("--robot", default=str(DEFAULT_ROBOT), help="robot TOML file")
    p.add_argument("--q", type=float, nargs="+", help="configuration (10 numbers); default q0")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def cmd_solvers(args: argparse.Namespace) -> int:
    """``wmm-qp solvers``: the installed QP backends, one a line (or a JSON list)."""

    from wmm_qp.control.qp import available_solvers

    names = available_solvers()
    if args.json:
        print(json.dumps(names))
    else:
        for name in names:
            print(name)
    return EXIT_OK


def add_solvers_args(p: argparse.ArgumentParser) -> None:
    """Arguments of ``wmm-qp solvers``."""
    p.add_argument("--json", action="store_true", help="print a JSON list")
