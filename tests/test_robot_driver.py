"""The controller's loop drives a robot that only reads and commands, as a real robot's
driver does: no step, no ground truth. The robot here is a MuJoCo model that the driver
advances itself, one control period, when the loop asks for the next sample after a
command (docs/design.md, section 5: the robot's timing)."""

from __future__ import annotations

import numpy as np

from wmm_qp.paths import TASKS_DIR
from wmm_qp.records.runlog import RunLog
from wmm_qp.robot.interface import RobotDriver, SensorReading
from wmm_qp.runtime.guard import STALE
from wmm_qp.runtime.pipeline import Pipeline
from wmm_qp.runtime.simulation import Simulation
from wmm_qp.sim import make_plant
from wmm_qp.status import FALLBACK, status_code
from wmm_qp.task import load_task

TICKS = 150


class MujocoBehindADriver(RobotDriver):
    """A MuJoCo robot seen through a driver: ``read`` waits for the next sample (here:
    advances the model one period under the held command, once a command came since
    the last sample); ``missed``: ticks at which the sample is late and the last one is
    returned again."""

    def __init__(self, task, robot, missed=()) -> None:
        self._model = make_plant(task, robot=robot)  # the hardware: never seen by the loop
        self.period_s = self._model.period_s
        self.missed = set(missed)
        self.reads = 0
        self._last: SensorReading | None = None
        self._commanded = False

    def reset(self, q0: np.ndarray) -> None:
        self._model.reset(q0)
        self.reads, self._last, self._commanded = 0, None, False

    def read(self) -> SensorReading:
        if self._commanded:
            self._model.step()  # the period passes under the held command
            self._commanded = False
        late = self.reads in self.missed and self._last is not None
        self.reads += 1
        if not late:
            self._last = self._model.read()
        return self._last

    def command(self, u: np.ndarray) -> None:
        self._model.command(u)
        self._commanded = True


def _task():
    return load_task(TASKS_DIR / "admittance_feae.toml").with_overrides(duration_s=1.5)


def test_the_loop_drives_a_robot_that_only_reads_and_commands_as_it_drives_the_simulator(robot):
    task = _task()
    driver = MujocoBehindADriver(task, robot)
    assert not hasattr(driver, "step") and not hasattr(driver, "truth")
    pipe = Pipeline(task, robot, plant=driver)
    driven = RunLog(capacity=TICKS)
    for i in range(TICKS):
        pipe.tick(i, driven)
    simulated = RunLog(capacity=TICKS)
    sim = Simulation(Pipeline(task, robot))
    for i in range(TICKS):
        sim.tick(i, simulated)
    # the same readings and commands, bit for bit: the loop needs nothing but the two
    for name in ("q_meas", "tau_m_nm", "f_est_world_n", "u_cmd", "status"):
        np.testing.assert_array_equal(driven[name], simulated[name], err_msg=name)
    assert np.abs(driven["u_cmd"]).max() > 0.0  # it did move the robot
    # no truth from a driver: its columns stay empty, the clock is the loop's
    assert np.isnan(driven["q"]).all() and np.isnan(driven["f_true_world_n"]).all()
    np.testing.assert_array_equal(driven["t_s"], np.arange(TICKS) * task.control_dt_s)


def test_a_sample_that_misses_its_period_is_refused_as_stale_and_the_robot_brakes(robot):
    task = _task()
    late = (60, 61)
    driver = MujocoBehindADriver(task, robot, missed=late)
    pipe = Pipeline(task, robot, plant=driver)
    log = RunLog(capacity=TICKS)
    for i in range(TICKS):
        pipe.tick(i, log)
    stale = np.flatnonzero(log["fault_handled"].astype(int) & STALE)
    np.testing.assert_array_equal(stale, late)
    # the refused ticks hold still: the braking command, the reference frozen
    assert (log["status"][list(late)] == status_code(FALLBACK)).all()
    np.testing.assert_array_equal(log["x_d_m"][late[0]], log["x_d_m"][late[0] - 1])
    assert pipe.guard.refused[STALE] == len(late)
