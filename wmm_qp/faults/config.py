"""The ``[faults]`` table of a task file: faults injected into a run, on purpose.

Every fault is off by default. A window is ``[start_s, end_s]`` (simulation time, s;
an empty array means off); it must hold a control tick of the run (a window that holds
none would never fire: the task is refused, :func:`wmm_qp.task.check_timing`). During a
window:

- ``stale_s``: sensor dropout. The plant keeps returning the last reading it took before
  the window (same time stamp, same values): stale readings.
- ``nan_s``: the readings are NaN (q, dq and tau_m of the arm).
- ``tau_spike_at_s`` / ``tau_spike_duration_s`` / ``tau_spike_joint`` /
  ``tau_spike_nm``: the torque sensor of one arm joint (1..7) reads ``tau_spike_nm``
  (Nm) more than the truth for ``tau_spike_duration_s``; off when ``tau_spike_nm`` is 0.
  ``tau_spike_ramp_s`` > 0 makes it a ramp: the offset grows linearly to ``tau_spike_nm``
  over that time (a drifting sensor), then stays until the end of the duration.
- ``solver_raises_s``: the controller's QP backend raises instead of solving;
  ``solver_exception`` chooses what it raises: ``solver_error`` (the package's
  SolverError, what a backend raises on a failed solve) or ``unexpected`` (a
  RuntimeError, an exception nobody planned for).
- ``infeasible_s``: the QP handed to the backend gets two conflicting bounds on
  ``infeasible_joint`` (index into q, 0..9): x_k <= -1 rad/s and x_k >= +1 rad/s. The
  real solver then has an infeasible problem to report.
- ``weak_joint_s`` / ``weak_joint`` / ``weak_torque_fraction``: the servo of one arm
  joint (1..7) delivers at most that fraction of its torque limit (a motor derated when
  hot, a sagging supply); the controller and the observer still take the robot file's
  limit. Under a load it could carry, the arm sags: a handle that sinks.

Configurations at a singularity, joints at their limits and forces far beyond the
design need no fault: they are a task file's ``q0`` and ``[[forces]]``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from wmm_qp.options import option

SOLVER_EXCEPTIONS = ("solver_error", "unexpected")
WINDOWS = ("stale_s", "nan_s", "solver_raises_s", "infeasible_s", "weak_joint_s")


@dataclass(frozen=True)
class FaultConfig:
    stale_s: tuple = option(
        (), "sensor dropout window [start, end]: stale readings", unit="s",
        nonnegative=True, length=None,
    )  # fmt: skip
    nan_s: tuple = option(
        (), "NaN readings window [start, end]", unit="s", nonnegative=True, length=None
    )
    tau_spike_at_s: float = option(0.0, "torque-sensor spike start", unit="s", nonnegative=True)
    tau_spike_duration_s: float = option(
        0.01, "torque-sensor spike length", unit="s", positive=True
    )
    tau_spike_joint: int = option(2, "arm joint of the torque-sensor spike (1..7)", lo=1, hi=7)
    tau_spike_nm: float = option(0.0, "torque-sensor spike height (0 = off)", unit="Nm")
    tau_spike_ramp_s: float = option(
        0.0, "the spike grows linearly to its height over this time (0 = a step)", unit="s",
        nonnegative=True,
    )  # fmt: skip
    solver_raises_s: tuple = option(
        (), "window in which the QP backend raises", unit="s", nonnegative=True, length=None
    )
    solver_exception: str = option(
        "solver_error", "what the backend raises", choices=SOLVER_EXCEPTIONS
    )
    infeasible_s: tuple = option(
        (), "window in which the QP gets conflicting bounds", unit="s",
        nonnegative=True, length=None,
    )  # fmt: skip
    infeasible_joint: int = option(3, "index into q of the conflicting bounds (0..9)", lo=0, hi=9)
    weak_joint_s: tuple = option(
        (), "window in which one servo is weak [start, end]", unit="s", nonnegative=True,
        length=None,
    )  # fmt: skip
    weak_joint: int = option(4, "arm joint of the weak servo (1..7)", lo=1, hi=7)
    weak_torque_fraction: float = option(
        0.5, "the weak servo's torque limit, as a fraction of the robot file's", lo=1e-6, hi=1.0
    )

    def validate(self) -> None:
        """Cross-field rules (from_table calls it): a window is [] or [start, end], start < end."""
        for name in WINDOWS:
            w = getattr(self, name)
            if len(w) not in (0, 2):
                raise ValueError(f"{name}: must be [] or [start_s, end_s], has {len(w)} entries")
            if len(w) == 2 and not w[0] < w[1]:
                raise ValueError(f"{name}: must end after it starts, got [{w[0]}, {w[1]}]")

    @property
    def any(self) -> bool:
        """Whether any fault is configured (the loop installs no wrapper otherwise)."""
        return self.tau_spike_nm != 0.0 or any(getattr(self, n) for n in WINDOWS)

    @property
    def sensor_faults(self) -> bool:
        return bool(self.stale_s or self.nan_s or self.tau_spike_nm != 0.0)

    @property
    def plant_faults(self) -> bool:
        return bool(self.weak_joint_s)

    @property
    def solver_faults(self) -> bool:
        return bool(self.solver_raises_s or self.infeasible_s)

    def as_table(self) -> dict:
        """The task-file table of this config (for the run's metadata)."""
        return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v
                for f in fields(self)}  # fmt: skip
