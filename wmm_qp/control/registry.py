"""Objectives and constraints by name: the built-in ones, the ones registered from Python,
and the ones other packages declare as entry points.

A task file names the types it uses (``[stack]``); it never imports code by path. To make
a type of your own available:

- from Python: ``register_objective("base_heading", BaseHeading)`` (or
  ``register_constraint``) before the task is loaded;
- from a package: an entry point in its ``pyproject.toml``, found once installed::

      [project.entry-points."wmm_qp.objectives"]
      base_heading = "my_package.heading:BaseHeading"

mink's tasks and limits need no registration: ``mink.FrameTask``,
``mink.CollisionAvoidanceLimit``, ... name them (:mod:`wmm_qp.control.mink_types`).
An unknown name is answered with the list of every type that is available. The registry
sits above the elements: it names the built-in ones by module and imports one when it is
looked up; the elements import only their interfaces (:mod:`wmm_qp.control.stack`).
"""

from __future__ import annotations

import importlib
from importlib import metadata

from wmm_qp.control.stack.constraint import Constraint
from wmm_qp.control.stack.objective import Objective
from wmm_qp.errors import UnknownChoiceError, WmmError

OBJECTIVE_GROUP = "wmm_qp.objectives"
CONSTRAINT_GROUP = "wmm_qp.constraints"

# "module:Class" of each built-in type: imported when a stack is built, so that reading a
# task file's [stack] loads no element's code (and no numeric kernel)
BUILTIN_OBJECTIVES: dict[str, str] = {
    "ee_velocity": "wmm_qp.control.objectives.end_effector_velocity:EndEffectorVelocity",
    "feae": "wmm_qp.control.objectives.feae:FeaeVelocity",
    "feae_climb": "wmm_qp.control.objectives.feae:FeaeClimb",
    "torque_headroom": "wmm_qp.control.objectives.torque_headroom:TorqueHeadroom",
    "posture": "wmm_qp.control.objectives.posture:Posture",
    "joint_centring": "wmm_qp.control.objectives.joint_centring:JointCentring",
}
BUILTIN_CONSTRAINTS: dict[str, str] = {
    "joint_position": "wmm_qp.control.constraints.joint_position:JointPositionLimit",
    "joint_speed": "wmm_qp.control.constraints.joint_speed:JointSpeedLimit",
    "wheel_speed": "wmm_qp.control.constraints.wheel_speed:WheelSpeedLimit",
    "torque": "wmm_qp.control.constraints.torque:TorqueLimit",
    "acceleration_torque": "wmm_qp.control.constraints.acceleration_torque:AccelerationTorqueLimit",
    "joint_acceleration": "wmm_qp.control.constraints.joint_acceleration:JointAccelerationLimit",
    "load_envelope": "wmm_qp.control.constraints.load_envelope:LoadEnvelope",
    "wheel_acceleration": "wmm_qp.control.constraints.wheel_acceleration:WheelAccelerationLimit",
    "collision": "wmm_qp.control.constraints.collision:CollisionAvoidance",
}
_REGISTERED: dict[str, dict[str, type]] = {"objective": {}, "constraint": {}}
_BUILTIN = {"objective": BUILTIN_OBJECTIVES, "constraint": BUILTIN_CONSTRAINTS}
_GROUPS = {"objective": OBJECTIVE_GROUP, "constraint": CONSTRAINT_GROUP}
_BASES: dict[str, type] = {"objective": Objective, "constraint": Constraint}


def _builtin(kind: str, name: str) -> type:
    module, _, cls = _BUILTIN[kind][name].partition(":")
    return getattr(importlib.import_module(module), cls)


def register_objective(name: str, cls: type[Objective], *, replace: bool = False) -> None:
    """Make ``cls`` available to task files as the objective type ``name``."""
    _register("objective", name, cls, replace)


def register_constraint(name: str, cls: type[Constraint], *, replace: bool = False) -> None:
    """Make ``cls`` available to task files as the constraint type ``name``."""
    _register("constraint", name, cls, replace)


def unregister(name: str) -> None:
    """Forget a type registered from Python (not the built-in ones)."""
    for table in _REGISTERED.values():
        table.pop(name, None)


def _register(kind: str, name: str, cls: type, replace: bool) -> None:
    base, builtin = _BASES[kind], _BUILTIN[kind]
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise TypeError(f"{kind} {name!r}: {cls!r} is not a subclass of {base.__name__}")
    if not name.isidentifier():
        raise ValueError(f"{kind} name {name!r} must be an identifier")
    if name in builtin or (name in _REGISTERED[kind] and not replace):
        raise ValueError(f"{kind} type {name!r} is already registered")
    _REGISTERED[kind][name] = cls


def _entry_points(kind: str) -> dict[str, metadata.EntryPoint]:
    group = _GROUPS[kind]
    return {ep.name: ep for ep in metadata.entry_points(group=group)}


def available(kind: str) -> list[str]:
    """Every type name of ``kind`` ("objective" or "constraint") that a task may use,
    mink's classes (``mink.<Class>``) included."""
    from wmm_qp.control.mink_types import mink_names

    builtin = _BUILTIN[kind]
    names = set(builtin) | set(_REGISTERED[kind]) | set(_entry_points(kind))
    return sorted(names) + mink_names(kind)


def known(kind: str, name: str) -> bool:
    """Whether ``name`` is a type of ``kind`` that a task may use; mink is imported only
    for a ``mink.<Class>`` name (reading a task file without one loads no model)."""
    if name.startswith("mink."):
        from wmm_qp.control.mink_types import mink_names

        return name in mink_names(kind)
    return name in _BUILTIN[kind] or name in _REGISTERED[kind] or name in _entry_points(kind)


def lookup(kind: str, name: str) -> type:
    """The class registered as ``name``, or mink's class ``mink.<Class>`` as an element
    (:mod:`wmm_qp.control.mink_types`); UnknownChoiceError listing every available one."""
    base, group = _BASES[kind], _GROUPS[kind]
    if name.startswith("mink."):
        from wmm_qp.control.mink_types import mink_type

        return mink_type(kind, name)
    if name in _BUILTIN[kind]:
        return _builtin(kind, name)
    if name in _REGISTERED[kind]:
        return _REGISTERED[kind][name]
    ep = _entry_points(kind).get(name)
    if ep is None:
        raise UnknownChoiceError(f"{kind} type", name, available(kind))
    try:
        cls = ep.load()
    except Exception as exc:  # noqa: BLE001 - someone else's package: one line, named
        raise WmmError(f"entry point {group}:{name} ({ep.value}) failed to load: {exc}") from exc
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise WmmError(f"entry point {group}:{name} ({ep.value}) is not a {base.__name__}")
    return cls
