"""The `wmm-qp` command line. Each subcommand is a small function; exit 2 on bad input."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable

import numpy as np

from wmm_qp.errors import WmmError

EXIT_OK, EXIT_FAIL, EXIT_BAD_INPUT = 0, 1, 2


def _cmd_kinematics(args: argparse.Namespace) -> int:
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


COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None], Callable]] = {}


def _register(name: str, help_text: str, add_args: Callable, fn: Callable) -> None:
    COMMANDS[name] = (help_text, add_args, fn)


def _kinematics_args(p: argparse.ArgumentParser) -> None:
    from wmm_qp.robot import DEFAULT_ROBOT

    p.add_argument("--robot", default=str(DEFAULT_ROBOT), help="robot TOML file")
    p.add_argument("--q", type=float, nargs="+", help="configuration (10 numbers); default q0")
    p.add_argument("--json", action="store_true", help="print one JSON object")


_register(
    "kinematics",
    "forward kinematics, gravity and Jacobian rank at a configuration",
    _kinematics_args,
    _cmd_kinematics,
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="wmm-qp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (help_text, add_args, fn) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        add_args(p)
        p.set_defaults(_fn=fn)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on bad usage already
        return int(exc.code or 0)
    try:
        return int(args._fn(args))
    except WmmError as exc:
        print(f"wmm-qp {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
