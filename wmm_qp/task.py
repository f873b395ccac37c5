"""Task files: what the robot is asked to do, with which forces, gains and controller.

A task file describes an experiment (a run: the robot, where it starts, the forces on it,
the options of every part). It is not a task in mink's sense (an objective of the
controller's stack, :mod:`wmm_qp.control.stack`): those are a task file's ``[stack]``
levels. A task file is TOML (documented in tasks/README.md). Top-level keys:

    name, description            strings (name defaults to the file's stem)
    mode                         "closed_loop" (default) | "kinematic" | "hold"
    robot                        robot TOML, relative to the task file (default: the project's)
    q0                           10 numbers, or the name of a robot-file configuration
    duration_s, control_dt_s     positive numbers (s); duration_s at most MAX_DURATION_S,
                                 control_dt_s at most CONTROL_DT_MAX_S and a whole number
                                 of [plant] physics_dt_s steps
    allow_overload               true: forces beyond OVERLOAD_FACTOR times the robot
                                 file's rated support load run, as an overload experiment

Tables ``[controller] [feae] [admittance] [observer] [plant] [realism] [faults] [support]
[watchdog]``
hold exactly the options of their config classes; ``[[forces]]`` is a list of force
segments; ``[[obstacles]]`` the surroundings (:class:`wmm_qp.robot.obstacle.Obstacle`);
``[stack]``
(optional) declares the controller's stack of objectives and constraints, or without
``levels`` sets the options of the default stack's elements
(:mod:`wmm_qp.control.stack_spec`). Every error is a one-line :class:`TaskFileError`
naming the file and the dotted key.

Reading a task file loads no solver, no robot model (MuJoCo, pinocchio) and no numeric
kernel: what needs them is checked where the run is built
(:func:`wmm_qp.runtime.task_check.check_task`, also ``wmm-qp run --check``): the
solver is installed, the stack's options, a force's body, a start within the joints'
limits and clear of every obstacle. Forces beyond what the robot file says the arm can
carry (``OVERLOAD_FACTOR`` times ``[arm] rated_support_load_n``) are refused here unless
``allow_overload``. Sizes are bounded before anything is read: the task file
(``MAX_TASK_BYTES``), a csv force profile (``wmm_qp.task_tables.MAX_CSV_BYTES``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wmm_qp import tomlfile
from wmm_qp.control.admittance_config import AdmittanceConfig
from wmm_qp.control.config import ControllerConfig
from wmm_qp.control.feae_config import FeaeConfig
from wmm_qp.control.stack_spec import StackSpec, parse_stack, refuse_moved, with_blocks
from wmm_qp.control.support_config import SupportConfig
from wmm_qp.errors import RobotFileError, TaskFileError, UnknownChoiceError
from wmm_qp.estimation.config import ObserverConfig
from wmm_qp.faults.config import WINDOWS, FaultConfig
from wmm_qp.options import coerce, from_table
from wmm_qp.paths import DEFAULT_ROBOT
from wmm_qp.robot.obstacle import Obstacle
from wmm_qp.robot.params import RobotParams
from wmm_qp.runtime.watchdog_config import WatchdogConfig
from wmm_qp.sim.config import PlantConfig, RealismConfig
from wmm_qp.sim.forces import ForceSchedule, ForceSegment
from wmm_qp.task_tables import MAX_DURATION_S, parse_forces, parse_obstacles

if TYPE_CHECKING:
    from wmm_qp.control.stack import Stack

MODES = ("closed_loop", "kinematic", "hold")
CONTROL_DT_MAX_S = 0.1  # a 10 Hz loop: the admittance and observer are discretised at it
PHYSICS_DT_MIN_S = 1e-5
MAX_TASK_BYTES = 1_000_000  # the shipped task files are 1-4 kB
# a scene's forces may reach this many times the robot file's rated support load (the
# load the arm carries in use): beyond it no user, payload or fall is meant, and the
# joints would saturate and the plant diverge; allow_overload = true runs it anyway
OVERLOAD_FACTOR = 5.0
SECTIONS: dict[str, type] = {
    "controller": ControllerConfig,
    "feae": FeaeConfig,
    "admittance": AdmittanceConfig,
    "observer": ObserverConfig,
    "plant": PlantConfig,
    "realism": RealismConfig,
    "faults": FaultConfig,
    "support": SupportConfig,
    "watchdog": WatchdogConfig,
}
TOP_LEVEL = (
    "name",
    "description",
    "mode",
    "robot",
    "q0",
    "duration_s",
    "control_dt_s",
    "forces",
    "obstacles",
    "stack",
    "allow_overload",
)


@dataclass(frozen=True)
class Task:
    """A validated task file."""

    name: str
    path: Path | None
    robot_file: Path
    q0: np.ndarray
    duration_s: float
    control_dt_s: float
    mode: str = "closed_loop"
    description: str = ""
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    feae: FeaeConfig = field(default_factory=FeaeConfig)
    admittance: AdmittanceConfig = field(default_factory=AdmittanceConfig)
    observer: ObserverConfig = field(default_factory=ObserverConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    realism: RealismConfig = field(default_factory=RealismConfig)
    faults: FaultConfig = field(default_factory=FaultConfig)
    support: SupportConfig = field(default_factory=SupportConfig)
    watchdog: WatchdogConfig = field(default_factory=WatchdogConfig)
    forces: ForceSchedule = field(default_factory=ForceSchedule)
    # None: the default stack of the controller's kind; or a Stack built in Python
    # (``task.with_overrides(stack=Stack(...))``: mink's tasks and limits, say)
    stack: StackSpec | Stack | None = None
    obstacles: tuple[Obstacle, ...] = ()  # the surroundings, world frame
    allow_overload: bool = False  # forces beyond OVERLOAD_FACTOR x the rated load run
    inputs: tuple[Path, ...] = ()  # the files the task names besides the robot's (csv forces)

    def __post_init__(self) -> None:
        check_timing(self)

    @property
    def n_ticks(self) -> int:
        return int(round(self.duration_s / self.control_dt_s))

    def with_overrides(self, **sections: dict[str, Any] | Any) -> Task:
        """A copy with top-level fields replaced, or section options updated from a dict:
        ``task.with_overrides(controller={"kind": "pinv"}, duration_s=5.0)``. Section
        values are validated like the file's; what needs the robot's model or the
        solvers (the solver's name among them) where the run is built
        (:func:`wmm_qp.runtime.task_check.check_task`). A ``stack`` dict with levels
        replaces the stack; one without updates the default stack's blocks."""
        changes: dict[str, Any] = {}
        where = self.path or "<overrides>"
        for key, value in sections.items():
            if key == "stack" and isinstance(value, dict):
                changes[key] = with_blocks(self.stack, parse_stack(value, where))
            elif key in SECTIONS and isinstance(value, dict):
                if key == "controller":
                    refuse_moved(value, where)
                current = dataclasses.asdict(getattr(self, key))
                table = {k: list(v) if isinstance(v, tuple) else v for k, v in current.items()}
                table.update(value)
                changes[key] = from_table(SECTIONS[key], table, path=where, prefix=key)
            elif key in {f.name for f in dataclasses.fields(self)}:
                changes[key] = value
            else:
                raise TaskFileError(where, key, "unknown override")
        return dataclasses.replace(self, **changes)


def check_timing(task: Task) -> None:
    """The clocks of a task agree: a control period of whole physics steps, within
    (PHYSICS_DT_MIN_S, CONTROL_DT_MAX_S), and every fault window holding a control tick
    (one that holds none would never fire)."""
    where = task.path or "<overrides>"
    dt, h = task.control_dt_s, task.plant.physics_dt_s
    if not (0.0 < task.duration_s <= MAX_DURATION_S):  # also NaN
        raise TaskFileError(where, "duration_s", f"must be above 0 and at most"
                            f" {MAX_DURATION_S:g} s, got {task.duration_s:g}")  # fmt: skip
    if not dt <= task.duration_s:
        raise TaskFileError(where, "control_dt_s", "must not exceed duration_s")
    if dt > CONTROL_DT_MAX_S:
        raise TaskFileError(where, "control_dt_s", f"must be at most {CONTROL_DT_MAX_S:g} s"
                            f" (a {1 / CONTROL_DT_MAX_S:g} Hz loop), got {dt:g}")  # fmt: skip
    if dt < PHYSICS_DT_MIN_S:
        raise TaskFileError(where, "control_dt_s",
                            f"must be at least {PHYSICS_DT_MIN_S:g} s, got {dt:g}")  # fmt: skip
    if task.mode != "kinematic":  # the MuJoCo plant steps h at a time
        if h < PHYSICS_DT_MIN_S:
            raise TaskFileError(where, "plant.physics_dt_s",
                                f"must be at least {PHYSICS_DT_MIN_S:g} s, got {h:g}")  # fmt: skip
        if dt < h:
            raise TaskFileError(where, "control_dt_s", f"{dt:g} s is shorter than the physics"
                                f" step [plant] physics_dt_s = {h:g} s")  # fmt: skip
        steps = dt / h
        if abs(steps - round(steps)) > 1e-6 * steps:
            raise TaskFileError(
                where,
                "plant.physics_dt_s",
                f"must divide control_dt_s = {dt:g} s into whole steps ({dt:g} / {h:g} ="
                f" {steps:.4g}; the plant would run {round(steps) * h / dt:.3g} s per second)",
            )
    jitter = task.realism.jitter_s
    if task.mode == "closed_loop" and jitter > dt:
        raise TaskFileError(where, "realism.jitter_s", f"must be at most control_dt_s = {dt:g} s"
                            f" (a jitter of the control period beyond the period itself is no"
                            f" period), got {jitter:g}")  # fmt: skip
    _check_fault_windows(task, where)


def _holds_a_tick(window: tuple, dt: float, n: int) -> bool:
    """Whether some tick time ``i * dt`` (0 <= i < n), as the loop computes it, lies in
    ``[start, end)``."""
    start, end = window
    i0 = max(0, math.ceil(start / dt) - 1)
    return any(start <= i * dt < end for i in range(i0, min(n, i0 + 3)))


def _check_fault_windows(task: Task, where: object) -> None:
    f = task.faults
    windows = {name: getattr(f, name) for name in WINDOWS if getattr(f, name)}
    if f.tau_spike_nm != 0.0:
        windows["tau_spike_at_s"] = (f.tau_spike_at_s, f.tau_spike_at_s + f.tau_spike_duration_s)
    for name, window in windows.items():
        if not _holds_a_tick(window, task.control_dt_s, task.n_ticks):
            last = (task.n_ticks - 1) * task.control_dt_s
            raise TaskFileError(
                where,
                f"faults.{name}",
                f"[{window[0]:g}, {window[1]:g}] s holds no control tick (one every"
                f" {task.control_dt_s:g} s from 0 to {last:g} s): it would never fire",
            )
        if task.mode == "hold" and name in ("solver_raises_s", "infeasible_s"):
            raise TaskFileError(where, f"faults.{name}",
                                "a hold task runs no controller: it would never fire")  # fmt: skip


def _number(data: dict, key: str, path: Path, default: float, hi: float) -> float:
    """A positive number of seconds at most ``hi``."""

    def fail(reason: str) -> None:
        raise TaskFileError(path, key, reason)

    return coerce(data.get(key, default), float(default), {"positive": True, "hi": hi}, fail)


def _string(data: dict, key: str, path: Path, default: str) -> str:
    value = data.get(key, default)
    if not isinstance(value, str):
        raise TaskFileError(path, key, f"must be a string, got {value!r}")
    return value


def _read_table(path: Path) -> dict[str, Any]:
    """The task file's TOML table, its size bounded first; one line for what is wrong."""
    try:
        if not path.is_file():
            raise TaskFileError(path, None, "task file not found")
        size = path.stat().st_size
        if size > MAX_TASK_BYTES:
            raise TaskFileError(path, None, f"{size:,} bytes, more than a task file's"
                                f" {MAX_TASK_BYTES:,}")  # fmt: skip
        return tomlfile.loads(path.read_text())
    except OSError as exc:  # a name too long, no permission
        raise TaskFileError(path, None, f"cannot read it: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise TaskFileError(path, None, "not a text file") from exc
    except tomlfile.TOMLDecodeError as exc:
        raise TaskFileError(path, None, f"not valid TOML: {exc}") from exc


def _robot_and_q0(data: dict, path: Path) -> tuple[Path, RobotParams, np.ndarray]:
    """The robot file (relative to the task file), its parameters, and the start ``q0``:
    10 numbers or the name of one of the robot file's configurations."""
    robot_rel = _string(data, "robot", path, "")
    robot_file = (path.parent / robot_rel).resolve() if robot_rel else DEFAULT_ROBOT
    try:
        robot_params = RobotParams.load(robot_file)
    except RobotFileError as exc:
        raise TaskFileError(path, "robot", str(exc)) from exc
    q0_raw = data.get("q0", "q0")
    if isinstance(q0_raw, str):
        try:
            return robot_file, robot_params, robot_params.configuration(q0_raw)
        except UnknownChoiceError as exc:
            raise TaskFileError(path, "q0", str(exc)) from exc

    def fail(reason: str) -> None:
        raise TaskFileError(path, "q0", reason)

    q0 = np.asarray(coerce(q0_raw, (0.0,) * 10, {"length": 10, "unit": "m"}, fail))
    return robot_file, robot_params, q0


def load_task(path: str | Path, top_level: dict[str, Any] | None = None) -> Task:
    """Read and validate a task file (an experiment: robot, start, forces, options);
    ``top_level`` replaces top-level keys of the file before it is validated (``wmm-qp
    run --set duration_s=5``), checked as the file's. What needs the robot's model is
    checked where the run is built (:func:`wmm_qp.runtime.task_check.check_task`):
    reading a task file loads no model, solver or kernel."""
    path = Path(path)
    data = _read_table(path)
    data.update(top_level or {})
    for key in data:
        if key not in TOP_LEVEL and key not in SECTIONS:
            valid = ", ".join(sorted(TOP_LEVEL + tuple(SECTIONS)))
            raise TaskFileError(path, key, f"unknown key; valid keys: {valid}")
    robot_file, robot_params, q0 = _robot_and_q0(data, path)
    refuse_moved(data.get("controller"), path)
    stack = parse_stack(data["stack"], path) if "stack" in data else None
    mode = _string(data, "mode", path, "closed_loop")
    if mode not in MODES:
        raise TaskFileError(path, "mode", f"must be one of {', '.join(MODES)}, got {mode!r}")
    sections = {
        name: from_table(cls, data.get(name), path=path, prefix=name)
        for name, cls in SECTIONS.items()
    }
    allow_overload = data.get("allow_overload", False)
    if not isinstance(allow_overload, bool):
        reason = f"must be true or false, got {allow_overload!r}"
        raise TaskFileError(path, "allow_overload", reason)
    forces, inputs = parse_forces(data.get("forces"), path, robot_params)
    task = Task(
        name=_string(data, "name", path, path.stem),
        description=_string(data, "description", path, ""),
        path=path,
        robot_file=robot_file,
        q0=q0,
        duration_s=_number(data, "duration_s", path, 10.0, MAX_DURATION_S),
        control_dt_s=_number(data, "control_dt_s", path, 0.01, MAX_DURATION_S),
        mode=mode,
        forces=forces,
        stack=stack,
        obstacles=parse_obstacles(data.get("obstacles"), path),
        allow_overload=allow_overload,
        inputs=inputs,
        **sections,
    )
    check_overload(task, robot_params)
    return task


def peak_load_n(forces: ForceSchedule) -> tuple[float, int | None]:
    """The largest total force the schedule can put on the robot at one time (N, an upper
    bound: the sum of the peaks of the segments acting together) and the segment whose
    start it is reached at (None without forces)."""
    segs = forces.segments
    peaks = [_segment_peak_n(s) for s in segs]
    best, where = 0.0, None
    for i, s in enumerate(segs):
        total = sum(p for p, o in zip(peaks, segs, strict=True)
                    if o.start_s <= s.start_s < o.end_s)  # fmt: skip
        if total > best:
            best, where = total, i
    return best, where


def _segment_peak_n(seg: ForceSegment) -> float:
    if seg.recording is not None:
        return float(np.linalg.norm(seg.recording.forces_world_n, axis=1).max())
    peak = float(np.linalg.norm(seg.force_world_n))
    if seg.shape in ("sine", "chirp"):
        peak += float(np.linalg.norm(seg.offset_world_n))
    return peak


def overload_ratio(task: Task, rated_n: float | None) -> float | None:
    """The task's peak load as a multiple of the rated support load (None: no rating)."""
    if rated_n is None or not len(task.forces):
        return None
    return peak_load_n(task.forces)[0] / rated_n


def check_overload(task: Task, robot: RobotParams) -> None:
    """Refuse forces beyond OVERLOAD_FACTOR times the robot file's
    ``rated_support_load_n`` unless the task allows an overload (TaskFileError, one
    line)."""
    rated = robot.rated_support_load_n
    ratio = overload_ratio(task, rated)
    if ratio is None or ratio <= OVERLOAD_FACTOR or task.allow_overload:
        return
    peak, i = peak_load_n(task.forces)
    raise TaskFileError(
        task.path or "<overrides>",
        f"forces[{i}]",
        f"{peak:.4g} N on the robot at once is {ratio:.3g} times the arm's rated support"
        f" load ({rated:g} N, [arm] rated_support_load_n of {robot.path.name}); a scene"
        f" may reach {OVERLOAD_FACTOR:g} times it ({OVERLOAD_FACTOR * rated:g} N): set"
        " allow_overload = true to run it as an overload experiment",
    )


def _option_rows(cls: type) -> list[str]:
    from wmm_qp.options import describe

    out = ["| key | default | unit | meaning |", "|---|---|---|---|"]
    for key, default, unit, doc in describe(cls):
        if isinstance(default, tuple):
            default = "[" + ", ".join(f"{v:g}" for v in default) + "]"
        elif isinstance(default, bool):
            default = str(default).lower()
        elif isinstance(default, str):
            default = f'"{default}"'
        doc = " ".join(str(doc).split()).replace("|", "\\|")
        out.append(f"| `{key}` | `{default}` | {unit} | {doc} |")
    return out


def options_markdown() -> str:
    """The option tables of every task-file section and of every built-in stack element,
    as Markdown (for tasks/README.md)."""
    import dataclasses as dc
    import sys

    from wmm_qp.control.registry import BUILTIN_CONSTRAINTS, BUILTIN_OBJECTIVES, lookup

    out = []
    for name, cls in SECTIONS.items():
        out += [f"### `[{name}]`", "", *_option_rows(cls), ""]
    for kind, table in (("objective", BUILTIN_OBJECTIVES), ("constraint", BUILTIN_CONSTRAINTS)):
        for name in table:
            cls = lookup(kind, name)
            doc = (sys.modules[cls.__module__].__doc__ or "").strip().splitlines()[0]
            out += [f"#### {kind} `{name}`", "", doc.replace("|", "\\|"), ""]
            if dc.fields(cls.Options):
                out += [*_option_rows(cls.Options), ""]
    return "\n".join(out)


if __name__ == "__main__":  # python -m wmm_qp.task: print the option tables
    print(options_markdown())
