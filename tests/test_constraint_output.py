"""Constraints of a fixed shape computed into the assembler's buffers: each one's compiled
rows equal the numpy formula of its docstring, and the assembler's stacked buffers give
the same bounds as stacking each constraint's ``compute`` into new arrays (also with a
``varying_rows`` constraint spliced in between)."""

import numpy as np
import pytest

from wmm_qp.control.configuration import Configuration, Kinematics
from wmm_qp.control.constraints import (
    AccelerationTorqueLimit,
    JointPositionLimit,
    JointSpeedLimit,
    TorqueLimit,
    WheelAccelerationLimit,
    WheelSpeedLimit,
)
from wmm_qp.control.stack import BoundAssembler, Inequalities, Names
from wmm_qp.control.stack.constraint import ADMIT_PREVIOUS, Constraint
from wmm_qp.testing import random_configuration

DT = 0.01


def _states(robot, n, seed):
    kin = Kinematics(robot)
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = random_configuration(robot, rng)
        yield Configuration(
            kin, q, rng.normal(0, 0.5, robot.nq), f_ext_world_n=rng.normal(0, 15, 3),
            f_rate_world_n_s=rng.normal(0, 30, 3), wheel_speed_rad_s=rng.normal(0, 3, 4),
        )  # fmt: skip


def test_torque_rows_equal_the_numpy_formula(robot):
    for load_rate in (False, True):
        options = TorqueLimit.Options(margin=0.9, horizon_s=0.2, load_rate=load_rate)
        lim = TorqueLimit(robot, options)
        for s in _states(robot, 40, 1):
            got = lim.compute(s, DT)
            T = 0.2
            r = s.tau_s_rate_nm_s * T if load_rate else np.zeros(7)
            G = np.vstack((s.dtau_s_dq * T, -(s.dtau_s_dq * T)))
            h = np.concatenate((lim.tau_max_nm - s.tau_s_nm - np.maximum(r, 0.0),
                                lim.tau_max_nm + s.tau_s_nm + np.minimum(r, 0.0)))  # fmt: skip
            assert np.array_equal(got.G, G) and np.array_equal(got.h, h)
            assert got.lb is None and got.ub is None


def test_wheel_rows_equal_the_numpy_formula(robot):
    speed = WheelSpeedLimit(robot, WheelSpeedLimit.Options(scale=0.8))
    accel = WheelAccelerationLimit(robot)
    nb = robot.n_base
    for s in _states(robot, 20, 2):
        B = s.wheel_matrix
        G = np.zeros((8, robot.nq))
        G[:4, :nb], G[4:, :nb] = B, -B
        a = speed.compute(s, DT)
        assert np.array_equal(a.G, G) and np.array_equal(a.h, np.full(8, speed.w_max))
        step = accel.accel_max_rad_s2 * DT
        u = s.wheel_speed_rad_s
        b = accel.compute(s, DT)
        assert np.array_equal(b.G, G)
        assert np.array_equal(b.h, np.concatenate((u + step, step - u)))


def test_boxes_equal_the_numpy_formula(robot):
    pos = JointPositionLimit(robot)
    speed = JointSpeedLimit(robot, JointSpeedLimit.Options(scale=0.7))
    for s in _states(robot, 20, 3):
        box = pos.compute(s, DT)
        a = pos.ddq_max_rad_s2  # inf on the base; at most the speed that brakes in time
        d_hi, d_lo = np.maximum(pos.q_hi - s.q, 0.0), np.maximum(s.q - pos.q_lo, 0.0)
        ub = np.minimum(np.maximum(0.0, pos.gain * (pos.q_hi - s.q) / DT), np.sqrt(a * d_hi))
        lb = np.maximum(np.minimum(0.0, pos.gain * (pos.q_lo - s.q) / DT), -np.sqrt(a * d_lo))
        assert np.array_equal(box.ub, ub) and np.array_equal(box.lb, lb)
        assert box.G is None and box.h is None
        sp = speed.compute(s, DT)
        assert np.array_equal(sp.ub[3:], 0.7 * np.asarray(robot.params.dq_max_rad_s))
        assert np.all(np.isinf(sp.ub[:3])) and np.array_equal(sp.lb, -sp.ub)


class _Plain(Constraint):
    """A constraint whose rows vary: on even ticks a box and two rows, on odd ones
    nothing (like the clearance pairs)."""

    varying_rows = True

    def __init__(self, nq: int, softening: str) -> None:
        super().__init__(nq)
        self.softening, self.k = softening, 0

    def names(self) -> Names:
        return Names(box=tuple(f"e{i}_plain" for i in range(self.nq)))

    def compute(self, state, dt, out=None) -> Inequalities:
        self.k += 1
        if self.k % 2:
            return Inequalities()
        rng = np.random.default_rng(self.k)
        ub = np.full(self.nq, np.inf)
        ub[4] = 0.3
        return Inequalities(ub=ub, G=rng.normal(size=(2, self.nq)), h=rng.normal(size=2),
                            row_names=(f"p{self.k}a", f"p{self.k}b"))  # fmt: skip


def _stacked(constraints, state, assembler):
    """The bounds from each constraint's compute, stacked in the assembler's order."""
    parts = [c for c in constraints if c.softening != ADMIT_PREVIOUS]
    parts += [c for c in constraints if c.softening == ADMIT_PREVIOUS]
    lbs, ubs, Gs, hs, names = [], [], [], [], []
    for c in parts:
        i = c.compute(state, DT)
        if i.lb is not None or i.ub is not None:
            lbs.append(np.full(state.q.size, -np.inf) if i.lb is None else i.lb)
            ubs.append(np.full(state.q.size, np.inf) if i.ub is None else i.ub)
        if i.G is not None and i.G.shape[0]:
            Gs.append(i.G)
            hs.append(i.h)
            names += i.row_names or c.names().rows
    return np.array(lbs), np.array(ubs), np.concatenate(Gs), np.concatenate(hs), tuple(names)


@pytest.mark.parametrize("softening", ["no_worse", ADMIT_PREVIOUS])
def test_the_in_place_assembly_equals_the_stacked_computes(robot, softening):
    def build():
        return [
            JointPositionLimit(robot), JointSpeedLimit(robot), WheelSpeedLimit(robot),
            _Plain(robot.nq, softening), TorqueLimit(robot, TorqueLimit.Options(load_rate=True)),
            AccelerationTorqueLimit(robot), WheelAccelerationLimit(robot),
        ]  # fmt: skip

    mine, theirs = build(), build()
    assembler = BoundAssembler(mine, robot.nq, robot.n_base)
    kept = []
    for s in _states(robot, 12, 4):
        b = assembler.assemble(s, DT)
        lbs, ubs, G, h_raw, names = _stacked(theirs, s, assembler)
        assert np.array_equal(b.G, G) and np.array_equal(b.h_raw, h_raw)
        assert b.row_names == names
        own = np.array([lb for _, lb, _ in b.boxes]), np.array([ub for _, _, ub in b.boxes])
        assert np.array_equal(own[0], lbs) and np.array_equal(own[1], ubs)
        kept.append((b, b.G.copy(), b.h_raw.copy(), own[0].copy()))
    for b, G, h_raw, lbs in kept:  # a later tick does not change an earlier BoundSet
        assert np.array_equal(b.G, G) and np.array_equal(b.h_raw, h_raw)
        assert np.array_equal(np.array([lb for _, lb, _ in b.boxes]), lbs)
