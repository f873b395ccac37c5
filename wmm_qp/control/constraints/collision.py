"""Collision avoidance: a velocity damper on every close pair's distance."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.control.stack.constraint import Constraint, Inequalities, Names
from wmm_qp.options import CheckedOptions, option
from wmm_qp.robot.clearance import ClearanceScene


class CollisionAvoidance(Constraint):
    """For each pair (robot geom, obstacle) closer than d_i, and each self-collision pair
    closer than its own d_i, the distance may shrink only at a rate that goes to zero at
    the safety distance d_s (Faverjon and Tournassoud's velocity damper):

        dd/dt = n^T (J_2(p_2) - J_1(p_1)) dq  >=  -xi (d - d_s) / (d_i - d_s),

    one row per pair (its closest points; :mod:`wmm_qp.robot.clearance`):
    n^T (J_1 - J_2) dq <= xi (d - d_s) / (d_i - d_s). Beyond d_i a pair gives no row.
    Inside d_s the right side would be negative (separate); it is floored at
    -``recovery_m_s``. The default 0 holds such a pair's distance (no further approach)
    without pushing it apart: the damper keeps pairs outside d_s in operation, so a pair
    inside it comes from a start or a disturbance, and pushing several overlapping
    features apart at once asks for joint speeds and torques the arm should not spend on
    it (the stack's recovery level, which a negative right side starts, would). A
    positive ``recovery_m_s`` separates such a pair at up to that speed. Obstacles come
    from the task file's ``[[obstacles]]``, the robot's geoms and self pairs from its
    robot file's ``[collision]`` table.
    """

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        safety_m: float = option(
            0.05, "robot-obstacle distance the damper stops at", unit="m", nonnegative=True
        )
        influence_m: float = option(
            0.30, "robot-obstacle distance below which the damper acts", unit="m", positive=True
        )
        gain_m_s: float = option(
            0.25, "approach speed allowed at the influence distance", unit="m/s", positive=True
        )
        self_collision: bool = option(True, "also the robot file's self-collision pairs")
        self_safety_m: float = option(
            0.02, "self-collision distance the damper stops at", unit="m", nonnegative=True
        )
        self_influence_m: float = option(
            0.08, "self-collision distance below which the damper acts", unit="m",
            positive=True,
        )  # fmt: skip
        recovery_m_s: float = option(
            0.0, "separation speed asked of a pair inside its safety distance (0: hold it)",
            unit="m/s", nonnegative=True,
        )  # fmt: skip

        def validate(self) -> None:
            for pre in ("", "self_"):
                d_s, d_i = getattr(self, f"{pre}safety_m"), getattr(self, f"{pre}influence_m")
                if not d_s < d_i:
                    raise ValueError(f"{pre}safety_m: must be below {pre}influence_m, got"
                                     f" {d_s!r} >= {d_i!r}")  # fmt: skip

    varying_rows = True

    def __init__(self, robot, obstacles=(), options: Options | None = None) -> None:
        super().__init__()
        self.options = o = options or self.Options()
        gain_m_s, recovery_m_s = o.gain_m_s, o.recovery_m_s
        safety_m, influence_m, self_collision = o.safety_m, o.influence_m, o.self_collision
        self_safety_m, self_influence_m = o.self_safety_m, o.self_influence_m
        self.gain_m_s, self.recovery_m_s = float(gain_m_s), float(recovery_m_s)
        self.scene = ClearanceScene(
            robot.params, obstacles, influence_m, self_influence_m if self_collision else 0.0
        )
        self.safety_m, self.influence_m = float(safety_m), float(influence_m)
        self.self_safety_m, self.self_influence_m = float(self_safety_m), float(self_influence_m)
        self.last_contacts = None  # the last tick's close pairs (for the log)

    @classmethod
    def from_params(cls, ctx, **params) -> CollisionAvoidance:
        return cls(ctx.robot, ctx.obstacles, cls.Options(**params))

    def names(self) -> Names:
        return Names()  # the rows are the close pairs of the tick (Inequalities.row_names)

    def compute(self, configuration, dt: float, out: Inequalities | None = None) -> Inequalities:
        c = self.scene.contacts(configuration.q)
        self.last_contacts = c
        if not len(c):
            return Inequalities()
        d_s = np.where(c.is_self, self.self_safety_m, self.safety_m)
        d_i = np.where(c.is_self, self.self_influence_m, self.influence_m)
        h = np.maximum(self.gain_m_s * (c.dist_m - d_s) / (d_i - d_s), -self.recovery_m_s)
        G = -self.scene.rate_rows(c)
        names = tuple(f"clearance_{self.scene.pair_name(c, i)}" for i in range(len(c)))
        return Inequalities(G=G, h=h, row_names=names)
