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
``mink.CollisionAvoidanceLimit``, ... name them (:mod:`wmm_qp.control.stack.mink_types`).
An unknown name is answered with the list of every type that is available.
"""

from __future__ import annotations

from importlib import metadata

from wmm_qp.control.constraints import (
    AccelerationTorqueLimit,
    CollisionAvoidance,
    JointAccelerationLimit,
    JointPositionLimit,
    JointSpeedLimit,
    LoadEnvelope,
    TorqueLimit,
    WheelAccelerationLimit,
    WheelSpeedLimit,
)
from wmm_qp.control.objectives import (
    EndEffectorVelocity,
    FeaeClimb,
    FeaeVelocity,
    JointCentring,
    Posture,
    TorqueHeadroom,
)
from wmm_qp.control.stack.constraint import Constraint
from wmm_qp.control.stack.context import BuildContext  # noqa: F401 - a name of this module
from wmm_qp.control.stack.objective import Objective
from wmm_qp.errors import UnknownChoiceError, WmmError

OBJECTIVE_GROUP = "wmm_qp.objectives"
CONSTRAINT_GROUP = "wmm_qp.constraints"

BUILTIN_OBJECTIVES: dict[str, type[Objective]] = {
    "ee_velocity": EndEffectorVelocity,
    "feae": FeaeVelocity,
    "feae_climb": FeaeClimb,
    "torque_headroom": TorqueHeadroom,
    "posture": Posture,
    "joint_centring": JointCentring,
}
BUILTIN_CONSTRAINTS: dict[str, type[Constraint]] = {
    "joint_position": JointPositionLimit,
    "joint_speed": JointSpeedLimit,
    "wheel_speed": WheelSpeedLimit,
    "torque": TorqueLimit,
    "acceleration_torque": AccelerationTorqueLimit,
    "joint_acceleration": JointAccelerationLimit,
    "load_envelope": LoadEnvelope,
    "wheel_acceleration": WheelAccelerationLimit,
    "collision": CollisionAvoidance,
}
_REGISTERED: dict[str, dict[str, type]] = {"objective": {}, "constraint": {}}
_KINDS = {
    "objective": (Objective, BUILTIN_OBJECTIVES, OBJECTIVE_GROUP),
    "constraint": (Constraint, BUILTIN_CONSTRAINTS, CONSTRAINT_GROUP),
}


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
    base, builtin, _ = _KINDS[kind]
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise TypeError(f"{kind} {name!r}: {cls!r} is not a subclass of {base.__name__}")
    if not name.isidentifier():
        raise ValueError(f"{kind} name {name!r} must be an identifier")
    if name in builtin or (name in _REGISTERED[kind] and not replace):
        raise ValueError(f"{kind} type {name!r} is already registered")
    _REGISTERED[kind][name] = cls


def _entry_points(kind: str) -> dict[str, metadata.EntryPoint]:
    group = _KINDS[kind][2]
    return {ep.name: ep for ep in metadata.entry_points(group=group)}


def available(kind: str) -> list[str]:
    """Every type name of ``kind`` ("objective" or "constraint") that a task may use,
    mink's classes (``mink.<Class>``) included."""
    from wmm_qp.control.stack.mink_types import mink_names

    _, builtin, _ = _KINDS[kind]
    names = set(builtin) | set(_REGISTERED[kind]) | set(_entry_points(kind))
    return sorted(names) + mink_names(kind)


def lookup(kind: str, name: str) -> type:
    """The class registered as ``name``, or mink's class ``mink.<Class>`` as an element
    (:mod:`wmm_qp.control.stack.mink_types`); UnknownChoiceError listing every available
    one."""
    base, builtin, group = _KINDS[kind]
    if name.startswith("mink."):
        from wmm_qp.control.stack.mink_types import mink_type

        return mink_type(kind, name)
    if name in builtin:
        return builtin[name]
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
