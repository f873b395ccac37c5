"""Out of a blind start: the arm bends, before the cane follows anyone, to where its
joints feel a force at the handle in every direction.

The observer reads the handle's force from the joint torques, tau = J_m^T f; along a
direction J_m^T sends to zero it feels nothing. The straight arm (q = 0) has J_m's
singular values 1.04, 0, 0 m: a sideways push and a payload go unseen, and nothing in
the stack moves it (no joint carries the arm's weight there, and FEAE's H has its pole
there). The sensing measure

    m(q) = 1 / sqrt(sum_i 1 / sigma_i(J_m)^2)     (m; <= sigma_min, 0 where singular)

is symmetric in the three singular values (its gradient does not jump between two
nearly equal weak directions). Where a run starts with m below ``floor_m``, the path out
is planned once: steps of ``step_rad`` along m's gradient projected on the arm motions
that keep the handle's horizontal position and its orientation (the null space of
those five rows of the arm's Jacobian), until m reaches the floor. At q = 0 itself
the gradient is zero (m grows with the square of the bend there); the first steps go
toward the robot file's ``q0``, projected the same way. So the handle only goes down:
from q = 0, 7.7 cm (joints 2, 4, 6 by -0.40, +0.94, -0.54 rad).

The path is followed in time by a smooth start and stop, s(t) = 3 tau^2 - 2 tau^3 of
its length, with T the least that keeps the joints' speed within ``speed_rad_s`` and
their acceleration within ``accel_rad_s2``.
"""

from __future__ import annotations

import math

import numpy as np

_FD_STEP_RAD = 1e-5
_G_MIN_M = 0.02  # |projected gradient| (m/rad) below which it does not point the way
_HELD_ROWS = [0, 1, 3, 4, 5]  # the handle's x, y and its orientation
_LOADED_RATIO = 0.5  # a start whose gravity torque passes this fraction of tau_lim


def sensing_measure(J_m: np.ndarray) -> float:
    """m = 1 / sqrt(sum_i 1 / sigma_i^2) of the 3 x 7 map J_m (m; 0 where it is singular)."""
    s = np.linalg.svd(J_m, compute_uv=False)
    if s[-1] <= 0.0:
        return 0.0
    return 1.0 / math.sqrt(float(np.sum(1.0 / (s * s))))


class ReadyMove:
    """The planned path out of a blind start (module docstring): ``at(t)`` gives the
    arm's reference (q_ref, dq_ref: 7 each, rad and rad/s) at t s after the start;
    ``duration_s`` its length in time."""

    def __init__(self, path_arm: np.ndarray, speed_rad_s: float, accel_rad_s2: float) -> None:
        self.path = np.asarray(path_arm, dtype=float)
        seg = np.linalg.norm(np.diff(self.path, axis=0), axis=1)
        self._s = np.concatenate([[0.0], np.cumsum(seg)])
        length = float(self._s[-1])
        # |dq_j/ds| <= 1 on the path (unit steps): the path's speed bounds each joint's
        self.duration_s = max(1.5 * length / speed_rad_s, math.sqrt(6.0 * length / accel_rad_s2))
        self.length_rad = length

    @classmethod
    def plan(
        cls,
        robot,
        q0: np.ndarray,
        floor_m: float = 0.13,
        step_rad: float = 0.01,
        speed_rad_s: float = 0.7,
        accel_rad_s2: float = 2.0,
        max_steps: int = 1000,
    ) -> ReadyMove | None:
        """The path out of ``q0`` (10), or None where q0 is not blind (m >= floor_m) or
        no path reaches the floor within ``max_steps`` steps."""
        nb = robot.n_base
        q = np.array(q0, dtype=float)
        m = sensing_measure(robot.jacobian(q)[:3, nb:])
        if m >= floor_m:
            return None
        home = robot.params.configuration("q0")[nb:]
        path = [q[nb:].copy()]
        for _ in range(max_steps):
            N = _held_null_space(robot.jacobian(q)[_HELD_ROWS, nb:])
            g = N @ (N.T @ _gradient(robot, q, m))
            if np.linalg.norm(g) < _G_MIN_M:
                g = N @ (N.T @ (home - q[nb:]))
            norm = float(np.linalg.norm(g))
            if norm == 0.0:
                return None
            q[nb:] += step_rad * g / norm
            path.append(q[nb:].copy())
            m = sensing_measure(robot.jacobian(q)[:3, nb:])
            if m >= floor_m:
                return cls(np.array(path), speed_rad_s, accel_rad_s2)
        return None

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(q_ref, dq_ref) of the arm at t_s (clamped to the path's end)."""
        tau = min(max(t_s / self.duration_s, 0.0), 1.0)
        s = self.length_rad * (3.0 * tau**2 - 2.0 * tau**3)
        ds_dt = self.length_rad * (6.0 * tau - 6.0 * tau**2) / self.duration_s
        k = int(min(np.searchsorted(self._s, s, side="right") - 1, len(self._s) - 2))
        seg = self._s[k + 1] - self._s[k]
        a = (s - self._s[k]) / seg if seg > 0 else 0.0
        q_ref = self.path[k] + a * (self.path[k + 1] - self.path[k])
        direction = (self.path[k + 1] - self.path[k]) / seg if seg > 0 else 0.0 * q_ref
        return q_ref, direction * ds_dt

    def done(self, t_s: float) -> bool:
        return t_s >= self.duration_s


def _gradient(robot, q: np.ndarray, m: float) -> np.ndarray:
    """dm/dq_arm (7) by forward differences."""
    nb = robot.n_base
    g = np.zeros(q.size - nb)
    q_step = q.copy()
    for j in range(nb, q.size):
        q_step[j] = q[j] + _FD_STEP_RAD
        g[j - nb] = (sensing_measure(robot.jacobian(q_step)[:3, nb:]) - m) / _FD_STEP_RAD
        q_step[j] = q[j]
    return g


def _held_null_space(J_held: np.ndarray) -> np.ndarray:
    """An orthonormal basis (7 x k) of the arm motions that move none of these rows."""
    _, s, vt = np.linalg.svd(J_held)
    rank = int(np.count_nonzero(s > 1e-6 * s[0])) if s.size and s[0] > 0 else 0
    return vt[rank:].T


class ReadyPhase:
    """The start's reconfiguration in a run: a controller of its own whose stack is the
    arm on the path (level 1), the handle held still as far as that allows (level 2:
    the base keeps its horizontal place), and the run's constraints, every bound kept.
    ``command(q, f, tau_m)`` while it lasts; ``done``; afterwards the run's controller
    takes over from its last command."""

    def __init__(self, move: ReadyMove, controller, dt_s: float) -> None:
        import dataclasses

        from wmm_qp.control.factory import make_controller
        from wmm_qp.control.objectives.arm_path import ArmPath
        from wmm_qp.control.objectives.end_effector_velocity import EndEffectorVelocity
        from wmm_qp.control.stack import Stack

        robot = controller.robot
        self.move, self.dt_s, self.ticks = move, float(dt_s), 0
        self.path = ArmPath(robot)
        hold = EndEffectorVelocity(robot)
        stack = Stack([[self.path], [hold]], list(controller.stack.constraints))
        cfg = dataclasses.replace(controller.cfg, kind="hqp")
        # the run's backend (the faults a campaign injects into it reach this phase too)
        self.controller = make_controller(cfg, controller.feae_cfg, robot, dt_s, stack=stack,
                                          backend=controller.backend)  # fmt: skip

    @classmethod
    def for_run(cls, controller, q0: np.ndarray, dt_s: float) -> ReadyPhase | None:
        """The phase where the run's controller solves a stack (not pinv) from a blind
        q0 that loads no joint beyond ``_LOADED_RATIO`` of its limit; None otherwise. A
        loaded blind pose (the straight arm tilted 60 degrees) the torque headroom moves
        out of; a path planned for the unloaded arm there asked what the torque bounds
        forbid (94 saturated ticks, the handle 37 cm off)."""
        if controller is None or controller.kind == "pinv":
            return None
        robot = controller.robot
        q0 = np.asarray(q0, dtype=float)
        tau_g = robot.gravity(q0[robot.n_base :])
        if np.max(np.abs(tau_g) / robot.params.tau_lim_nm) > _LOADED_RATIO:
            return None
        move = ReadyMove.plan(robot, q0)
        return cls(move, controller, dt_s) if move is not None else None

    @property
    def done(self) -> bool:
        return self.move.done(self.ticks * self.dt_s)

    def command(self, q: np.ndarray, f_world_n: np.ndarray, tau_m_nm=None):
        """This tick's ControlOutput: the path's reference at the phase's clock."""
        q_ref, dq_ref = self.move.at(self.ticks * self.dt_s)
        self.path.set_path(q_ref, dq_ref)
        self.ticks += 1
        return self.controller.step(q, np.zeros(6), f_world_n, tau_m_nm)
