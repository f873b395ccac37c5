"""The peers' side of ``wmm-qp bench``: mink's ``solve_ik`` and PlaCo's kinematics solver
on the bench's replayed problems.

Imports numpy, mink and (for PlaCo) placo only, never wmm_qp: the bench imports
``MinkTick`` from here for its own process, and runs this file as a script in the peer
environment (``wmm-qp bench --peer-env DIR``: PlaCo pins pinocchio 3.x, which the project's
pinocchio 4 excludes from one environment). As a script it reads one problem file (npz,
``write_problem``) and then answers one command per line on stdin, one JSON line each on
stdout; the bench process waits for each answer, so the two processes never time at once:

- ``pass NAME N``: N consecutive ticks of NAME ("placo" or "mink"), the ns of each;
- ``commands NAME``: dq (rad/s) of NAME at every tick of the problem;
- ``versions``: the peer environment's library versions.

The problem per tick: q (10), the end-effector target (x_d, R_d) and the reference twist
dx_r (6) our stack solves for. PlaCo's tick is the peers' strict two-level problem: the
end-effector frame task hard (an equality), then its regularisation task soft, joint
position and speed limits on (level 2, ||dq||^2, is its problem's own regularisation
term); its target is the pose one step of dx_r ahead
(x + dx_r,lin dt, exp(dx_r,ang dt) R), so that its step dq dt solves J dq = dx_r to first
order in dt. mink's tick: ``MinkTick``'s docstring.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np


class MinkTick:
    """mink's own tick: Configuration.update(q), the FrameTask target, the PostureTask
    target (= q: pure ||v||^2 regularisation), ``mink.solve_ik``.

    The same problem as the bench's wqp peer: FrameTask gain K_x dt makes J v = K_x (x_d -
    x) (mink's Delta q = v dt); costs 1 (frame) and 1/sqrt(w) (posture) give the weights
    w : 1; ConfigurationLimit (gain, margin as our joint_position); VelocityLimit on the
    seven arm joints at dq_max. mink has no wheel-speed rows (ours has 8 more inequality
    rows)."""

    def __init__(self, mj_model, q0, ee_frame: str, params: dict, solver: str) -> None:
        import mink

        self.mink, self.solver, self.dt = mink, solver, float(params["dt_s"])
        self.configuration = mink.Configuration(mj_model, np.array(q0, dtype=float))
        self.frame_task = mink.FrameTask(
            ee_frame,
            "body",
            position_cost=1.0,
            orientation_cost=1.0,
            gain=float(params["K_x"]) * self.dt,
        )
        self.posture_task = mink.PostureTask(mj_model, cost=1.0 / np.sqrt(params["w_task"]))
        self.limits = [
            mink.ConfigurationLimit(
                mj_model,
                gain=float(params["limit_gain"]),
                min_distance_from_limits=float(params["limit_margin_rad"]),
            ),
            mink.VelocityLimit(mj_model, {k: float(v) for k, v in params["dq_max"].items()}),
        ]
        self.failures = 0

    def targets(self, x_d: np.ndarray, R_d: np.ndarray) -> list:
        """mink SE3 targets of the ticks (made once, outside the timed ticks)."""
        SE3, SO3 = self.mink.SE3, self.mink.SO3
        return [
            SE3.from_rotation_and_translation(SO3.from_matrix(R), x)
            for x, R in zip(x_d, R_d, strict=True)
        ]

    def __call__(self, q: np.ndarray, target) -> np.ndarray | None:
        """dq (rad/s) at q toward the target, None where mink finds no solution."""
        self.configuration.update(q)
        self.frame_task.set_target(target)
        self.posture_task.set_target(q)
        try:
            return self.mink.solve_ik(
                self.configuration,
                [self.frame_task, self.posture_task],
                self.dt,
                self.solver,
                limits=self.limits,
            )
        except self.mink.NoSolutionFound:
            self.failures += 1
            return None


def write_problem(path, mjcf: str, ee_frame: str, q0, ticks: dict, params: dict) -> None:
    """The problem file the script reads: the model, the ticks (q, x_d, R_d, dx_r) and
    mink's parameters (``MinkTick``)."""
    np.savez(
        path,
        mjcf=np.array(mjcf),
        ee_frame=np.array(ee_frame),
        q0=np.asarray(q0, dtype=float),
        params=np.array(json.dumps(params)),
        **{k: np.asarray(v, dtype=float) for k, v in ticks.items()},
    )


class PlacoTick:
    """PlaCo's tick on the peers' two-level problem (this module's docstring)."""

    def __init__(self, mjcf: str, ee_frame: str, q0, dt_s: float) -> None:
        import pinocchio as pin
        import placo

        self.pin, self.dt, self.ee = pin, float(dt_s), ee_frame
        self.robot = placo.RobotWrapper(mjcf, placo.Flags.mjcf)
        self.robot.state.q = np.array(q0, dtype=float)
        self.robot.update_kinematics()
        self.solver = placo.KinematicsSolver(self.robot)
        self.solver.mask_fbase(False)
        self.solver.dt = self.dt
        self.solver.enable_joint_limits(True)
        self.solver.enable_velocity_limits(True)
        self.task = self.solver.add_frame_task(ee_frame, self.robot.get_T_world_frame(ee_frame))
        self.task.configure("end_effector", "hard", 1.0, 1.0)
        # level 2, ||dq||^2: the QP's own Tikhonov term (PlaCo's regularisation *task* gives
        # another dq, farther from the minimum norm, that moves with its weight)
        self.solver.problem.regularization = 1.0
        self.target = np.eye(4)
        self.failures = 0

    def __call__(self, q: np.ndarray, dx_r: np.ndarray) -> np.ndarray | None:
        robot, T = self.robot, self.target
        robot.state.q = q
        robot.update_kinematics()
        now = robot.get_T_world_frame(self.ee)
        T[:3, 3] = now[:3, 3] + dx_r[:3] * self.dt
        T[:3, :3] = self.pin.exp3(dx_r[3:] * self.dt) @ now[:3, :3]
        self.task.T_world_frame = T
        try:
            return self.solver.solve(False) / self.dt
        except RuntimeError:  # PlaCo's QPError: the hard task is infeasible here
            self.failures += 1
            return None


def _serve(problem_path: str) -> None:
    import os

    import mujoco

    # the answers on the real stdout; what the libraries print (PlaCo's "Loading model")
    # goes to stderr
    answers = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)

    p = np.load(problem_path)
    params = json.loads(str(p["params"]))
    mjcf, ee, q0 = str(p["mjcf"]), str(p["ee_frame"]), p["q0"]
    qs, dx_r = p["q"], p["dx_r"]
    mink = MinkTick(mujoco.MjModel.from_xml_path(mjcf), q0, ee, params, params["mink_solver"])
    mink_targets = mink.targets(p["x_d"], p["R_d"])
    ticks = {"mink": lambda k: mink(qs[k], mink_targets[k])}
    try:
        placo = PlacoTick(mjcf, ee, q0, params["dt_s"])
        ticks["placo"] = lambda k: placo(qs[k], dx_r[k])
    except ImportError:  # an environment without PlaCo still times mink
        placo = None
    clock, n = time.perf_counter_ns, len(qs)
    for line in sys.stdin:
        cmd = line.split()
        if not cmd:
            continue
        if cmd[0] == "quit":
            break
        if cmd[0] in ("pass", "commands") and (len(cmd) < 2 or cmd[1] not in ticks):
            answer = {"error": f"{line.strip()!r}: valid ticks: {', '.join(ticks)}"}
        elif cmd[0] == "pass":
            tick, count, out = ticks[cmd[1]], int(cmd[2]), []
            for k in range(count):
                t0 = clock()
                tick(k % n)
                out.append(clock() - t0)
            failures = {"mink": mink.failures, "placo": placo.failures if placo else 0}
            answer = {"ns": out, "failures": failures}
        elif cmd[0] == "commands":
            dqs = [ticks[cmd[1]](k) for k in range(n)]
            answer = {"dq": [None if d is None else np.asarray(d).tolist() for d in dqs]}
        elif cmd[0] == "versions":
            from importlib.metadata import PackageNotFoundError, version

            answer = {}
            for k in ("placo", "pin", "mink", "mujoco", "daqp", "numpy"):
                try:
                    answer[k] = version(k)
                except PackageNotFoundError:
                    pass
        else:
            answer = {"error": f"unknown command {cmd[0]!r}"}
        print(json.dumps(answer), file=answers, flush=True)


if __name__ == "__main__":
    _serve(sys.argv[1])
