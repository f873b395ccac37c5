"""The replayed workload: readings recorded from closed-loop runs of the bench task at 1 kHz,
and the end-effector targets of the peers' problems."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from wmm_qp.paths import TASKS_DIR

DEFAULT_TASK = TASKS_DIR / "admittance_feae.toml"
CONTROL_DT_S = 0.001


@dataclasses.dataclass
class Scenario:
    """Readings (and truths) recorded from a closed-loop run of ``task``."""

    name: str
    task: Any
    readings: list
    truths: list


class _Capture:
    """A plant wrapper that keeps every reading it hands out and the truth after it."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.readings: list = []
        self.truths: list = []

    def read(self):
        r = self.inner.read()
        self.readings.append(r)
        self.truths.append(self.inner.truth())
        return r

    def __getattr__(self, name: str):
        return getattr(self.inner, name)


def bench_scenarios(task, seconds: float) -> list[tuple[str, Any]]:
    """The two runs the readings come from (tasks, at 1 kHz)."""
    from wmm_qp.sim.forces import ForceSchedule, ForceSegment

    T = float(seconds)
    loaded = ForceSchedule(
        [
            ForceSegment(0.05 * T, 0.6 * T, (0.0, 10.9, 0.0), ramp_s=0.1 * T, kind="user"),
            ForceSegment(0.3 * T, T + 1.0, (0.0, 0.0, -31.0), ramp_s=0.1 * T, kind="payload"),
        ]
    )
    # q0 carries 10 N without reconfiguring (its joint 2 is at 26 Nm of 40 unloaded)
    q0_load = ForceSchedule(
        [
            ForceSegment(0.05 * T, T + 1.0, (0.0, 0.0, -10.0), ramp_s=0.2 * T, kind="payload"),
            ForceSegment(0.3 * T, 0.9 * T, (8.0, -6.0, 0.0), ramp_s=0.1 * T, kind="user"),
        ]
    )
    at_1khz = {"control_dt_s": CONTROL_DT_S, "plant": {"physics_dt_s": CONTROL_DT_S}}
    base = task.with_overrides(duration_s=T, **at_1khz)
    return [
        ("task_start", base.with_overrides(forces=loaded)),
        ("q0_loaded", base.with_overrides(forces=q0_load, q0=base_q0(task))),
    ]


def base_q0(task) -> np.ndarray:
    from wmm_qp.robot import RobotParams

    return RobotParams.load(task.robot_file).configuration("q0")


def record_workload(task, robot, seconds: float = 1.0) -> list[Scenario]:
    """Run each bench scenario closed loop (hqp on daqp-hier) and keep its readings."""
    from wmm_qp.records.runlog import RunLog
    from wmm_qp.runtime.pipeline import Pipeline
    from wmm_qp.runtime.simulation import Simulation
    from wmm_qp.sim import make_plant

    out = []
    for name, t in bench_scenarios(task, seconds):
        t = t.with_overrides(controller={"kind": "hqp", "solver": "daqp-hier"})
        capture = _Capture(make_plant(t, robot=robot))
        sim = Simulation(Pipeline(t, robot, plant=capture))
        log = RunLog(capacity=t.n_ticks)
        for i in range(t.n_ticks):
            sim.tick(i, log)
        out.append(Scenario(name, t, capture.readings, capture.truths))
    return out


def ee_targets(workload: list[Scenario], robot) -> list[tuple[np.ndarray, Any]]:
    """Per replayed tick: q and an end-effector target 1 cm and 2 degrees off its pose."""
    import pinocchio as pin

    rng = np.random.default_rng(0)
    out = []
    for s in workload:
        for r in s.readings:
            x, R = robot.fk(r.q)
            x_off = rng.normal(0.0, 0.01 / np.sqrt(3), 3)
            rot = pin.exp3(rng.normal(0.0, np.deg2rad(2.0) / np.sqrt(3), 3))
            out.append((r.q, (x + x_off, rot @ R)))
    return out
