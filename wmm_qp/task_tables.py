"""The arrays of tables of a task file: ``[[forces]]`` (the force schedule, csv profiles
read relative to the task file) and ``[[obstacles]]`` (the surroundings), each validated
to a one-line :class:`~wmm_qp.errors.TaskFileError` naming the dotted key.

A force on a body other than the handle is checked against the robot's model where the
run is built (:func:`wmm_qp.runtime.task_check.check_task`): reading the file loads no
model.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from wmm_qp.errors import TaskFileError
from wmm_qp.options import PHYSICAL_RANGES, coerce
from wmm_qp.robot.obstacle import Obstacle
from wmm_qp.robot.params import RobotParams
from wmm_qp.sim.forces import (
    FORCE_KINDS,
    FORCE_SHAPES,
    HANDLE,
    SWEEPS,
    ForceSchedule,
    ForceSegment,
)
from wmm_qp.sim.recorded_force import RecordedForce

MAX_DURATION_S = 86400.0  # a day of simulated time (and the memory check, records/memory.py)
MAX_CSV_BYTES = 16_000_000  # about 400,000 samples
_FORCE_UNITS = {"start_s": "s", "end_s": "s", "ramp_s": "s", "force_world_n": "N",
                "offset_world_n": "N", "frequency_hz": "Hz", "frequency_end_hz": "Hz",
                "phase_deg": "deg"}  # fmt: skip
_FORCE_KEYS = {
    "start_s": 0.0,
    "end_s": 0.0,
    "ramp_s": 0.0,
    "kind": "user",
    "shape": "trapezoid",
    "force_world_n": (0.0, 0.0, 0.0),
    "frequency_hz": 0.0,
    "frequency_end_hz": 0.0,
    "phase_deg": 0.0,
    "offset_world_n": (0.0, 0.0, 0.0),
    "sweep": "linear",
    "file": "",
    "body": "",
}


def parse_forces(
    raw: Any, path: Path, robot: RobotParams
) -> tuple[ForceSchedule, tuple[Path, ...]]:
    """The schedule of ``[[forces]]`` and the files its csv segments read."""
    segments, files = [], []
    for prefix, entry in _entries(raw, path, "forces", tuple(_FORCE_KEYS), ("start_s",)):
        values = {}
        for key, default in _FORCE_KEYS.items():
            if key not in entry:
                continue

            def fail(reason: str, where: str = f"{prefix}.{key}") -> None:
                raise TaskFileError(path, where, reason)

            meta = {
                "length": 3,
                "unit": _FORCE_UNITS.get(key, ""),
                "nonnegative": key in ("start_s", "ramp_s", "end_s"),
                "choices": {"kind": FORCE_KINDS, "shape": FORCE_SHAPES, "sweep": SWEEPS}.get(key),
            }
            values[key] = coerce(entry[key], default, meta, fail)
        shape = values.get("shape", "trapezoid")
        if shape == "csv":
            _recorded(values, entry, path, prefix)
            files.append(values.pop("source"))
        else:
            for key in ("end_s", "force_world_n"):
                if key not in entry:
                    raise TaskFileError(path, f"{prefix}.{key}", "missing")
            if "file" in entry:
                raise TaskFileError(path, f"{prefix}.file", f"not used by shape {shape!r}")
        if "ramp_s" not in values:
            values["ramp_s"] = min(0.5, (values["end_s"] - values["start_s"]) / 2)
        body = values.pop("body", HANDLE)
        if body not in (HANDLE, robot.handle_body):
            values["body"] = body  # one of the arm's bodies: check_task knows them
        try:
            seg = ForceSegment(**values)
            seg.validate()
        except ValueError as exc:
            key, _, reason = str(exc).partition(": ")
            raise TaskFileError(path, f"{prefix}.{key}", reason) from exc
        segments.append(seg)
    return ForceSchedule(segments), tuple(dict.fromkeys(files))


def _recorded(values: dict, entry: dict, path: Path, prefix: str) -> None:
    """A csv segment's recorded force into ``values``: the file relative to the task
    file, ``end_s`` at its last sample unless given, and its peak as the segment's force."""
    if "file" not in entry:
        raise TaskFileError(
            path, f"{prefix}.file", "missing (a csv segment reads its force from it)"
        )
    if "force_world_n" in entry:
        raise TaskFileError(path, f"{prefix}.force_world_n", "not used by shape 'csv' (the file"
                            " gives the force)")  # fmt: skip
    name = values.pop("file")
    csv = path.parent / name
    try:
        size = csv.stat().st_size if csv.is_file() else 0
        if size > MAX_CSV_BYTES:
            raise ValueError(f"{size:,} bytes, more than a force profile's {MAX_CSV_BYTES:,}")
        rec = RecordedForce.from_csv(csv)
    except ValueError as exc:
        raise TaskFileError(path, f"{prefix}.file", f"{name}: {exc}") from exc
    except OSError as exc:  # a name too long, a file that cannot be read
        raise TaskFileError(path, f"{prefix}.file", f"{name}: {exc.strerror or exc}") from exc
    peak = float(np.abs(rec.forces_world_n).max())
    if rec.end_s > MAX_DURATION_S or peak > PHYSICAL_RANGES["N"]:
        what = (f"its last sample at {rec.end_s:g} s is past {MAX_DURATION_S:g} s"
                if rec.end_s > MAX_DURATION_S else f"a force of {peak:g} N is past"
                f" +-{PHYSICAL_RANGES['N']:g} N")  # fmt: skip
        raise TaskFileError(path, f"{prefix}.file", f"{name}: {what} (tasks/README.md, Ranges)")
    values["recording"] = rec
    values["source"] = csv.resolve()
    values.setdefault("end_s", values["start_s"] + rec.end_s)
    values["force_world_n"] = rec.peak_world_n()
    values.setdefault("ramp_s", 0.0)


_OBSTACLE_KEYS = ("name", "shape", "pos_m", "size_m", "rpy_deg", "normal")


def _entries(raw: Any, path: Path, section: str, keys, required) -> list[tuple[str, dict]]:
    """The tables of an array of tables ``[[section]]``: (dotted prefix, table) each, with
    unknown and missing keys refused in one line."""
    if raw is None:
        return []
    if not isinstance(raw, list):
        raise TaskFileError(path, section, f"must be an array of tables ([[{section}]])")
    out = []
    for i, entry in enumerate(raw):
        prefix = f"{section}[{i}]"
        if not isinstance(entry, dict):
            raise TaskFileError(path, prefix, "must be a table")
        for key in entry:
            if key not in keys:
                valid = ", ".join(keys)
                raise TaskFileError(path, f"{prefix}.{key}", f"unknown key; valid keys: {valid}")
        for key in required:
            if key not in entry:
                raise TaskFileError(path, f"{prefix}.{key}", "missing")
        out.append((prefix, entry))
    return out


def parse_obstacles(raw: Any, path: Path) -> tuple[Obstacle, ...]:
    out: list[Obstacle] = []
    for i, (prefix, entry) in enumerate(
        _entries(raw, path, "obstacles", _OBSTACLE_KEYS, ("shape", "pos_m"))
    ):
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in entry.items()}
        for key, unit in (("pos_m", "m"), ("size_m", "m"), ("rpy_deg", "deg"), ("normal", "")):
            if key in entry:  # numbers within their physical range; Obstacle checks shapes

                def fail(reason: str, where: str = f"{prefix}.{key}") -> None:
                    raise TaskFileError(path, where, reason)

                values[key] = coerce(entry[key], (0.0,), {"length": None, "unit": unit}, fail)
        values.setdefault("name", f"{entry['shape']}_{i}")
        try:
            ob = Obstacle(**values)
        except (TypeError, ValueError) as exc:
            raise TaskFileError(path, prefix, str(exc)) from exc
        if any(o.name == ob.name for o in out):
            raise TaskFileError(path, f"{prefix}.name", f"{ob.name!r} is named twice")
        out.append(ob)
    return tuple(out)
