"""Joint position limits as velocity bounds over one tick, with a margin."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.compiled import F8, V, kernel
from wmm_qp.control.stack.constraint import Constraint, Inequalities, Names
from wmm_qp.options import CheckedOptions, option


class JointPositionLimit(Constraint):
    """For each limited joint i, with q_hi = q_upper - margin, q_lo = q_lower + margin:

        max(0, gain (q_hi - q_i) / dt)  >=  dq_i  >=  min(0, gain (q_lo - q_i) / dt)

    ``gain`` in (0, 1] is the fraction of the remaining distance one tick may use (as
    mink's ConfigurationLimit). An arm joint's bound is also at most sqrt(ddq_max d), d
    its distance to the bound (robot file, ``[arm] ddq_max_rad_s2``): the speed from which
    it stops at d decelerating at ddq_max / 2, so that a joint running into its bound
    brakes within its acceleration limit (constraints/joint_acceleration.py) instead of
    asking a stop in a tick; the exponential approach binds only within ddq_max dt^2 /
    gain^2 of the bound (2 mrad at 100 Hz), where it asks less. Unlike mink's, a joint
    already past q_hi (inside the margin band, or beyond) gets the bound 0 there: it may
    not go further, may go back, and zero velocity stays feasible. Continuous joints and
    the base are unbounded.
    """

    @dataclass(frozen=True)
    class Options(CheckedOptions):
        margin_rad: float = option(
            0.08, "joints stay this far inside their position limits", unit="rad",
            nonnegative=True,
        )  # fmt: skip
        gain: float = option(
            0.5, "fraction of the distance to a position bound one tick may use", lo=1e-6, hi=1.0
        )

    def __init__(self, robot, options: Options | None = None) -> None:
        super().__init__(robot.nq)
        self.options = options = options or self.Options()
        self.gain = float(options.gain)
        margin_rad = self.margin_rad = float(options.margin_rad)
        self.q_hi = robot.q_upper - margin_rad
        self.q_lo = robot.q_lower + margin_rad
        self._names = tuple(f"{n}_position" for n in robot.joint_names)
        self.ddq_max_rad_s2 = np.full(robot.nq, np.inf)
        self.ddq_max_rad_s2[robot.n_base :] = robot.params.ddq_max_rad_s2

    def names(self) -> Names:
        return Names(box=self._names)

    def compute(self, configuration, dt: float, out: Inequalities | None = None) -> Inequalities:
        out = self.output(out)
        _box(configuration.q, self.q_lo, self.q_hi, self.gain, dt, self.ddq_max_rad_s2, out.lb,
             out.ub)  # fmt: skip
        return out


@kernel((V, V, V, F8, F8, V, V, V))
def _box(q, q_lo, q_hi, gain, dt, ddq_max, lb, ub):  # pragma: no cover - compiled
    """ub = max(0, min(gain d_hi / dt, sqrt(ddq_max d_hi))), d_hi = q_hi - q, and lb
    likewise below, into lb, ub. On every entry: an unbounded one gives +-inf from q_hi =
    inf / q_lo = -inf, the value it keeps (q is finite)."""
    for i in range(q.shape[0]):
        d_hi, d_lo = q_hi[i] - q[i], q[i] - q_lo[i]
        ub[i] = max(0.0, gain * d_hi / dt)
        lb[i] = min(0.0, -gain * d_lo / dt)
        if ub[i] > 0.0 and ddq_max[i] < np.inf:
            ub[i] = min(ub[i], np.sqrt(ddq_max[i] * d_hi))
        if lb[i] < 0.0 and ddq_max[i] < np.inf:
            lb[i] = max(lb[i], -np.sqrt(ddq_max[i] * d_lo))
