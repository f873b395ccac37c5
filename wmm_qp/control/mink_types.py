"""mink's tasks and limits as stack element types of a task file: ``type = "mink.<Class>"``.

    [stack]
    levels = [["ee_velocity"], ["reach"]]
    constraints = ["joint_position", "self_clear"]

    [stack.reach]
    type = "mink.FrameTask"            # any task class mink exports
    frame_name = "end_effector"        # the class's own arguments, by name
    frame_type = "body"
    position_cost = 1.0                # a number or an array
    orientation_cost = [0.5, 0.5, 0.0]
    target_position_world_m = [0.6, 0.0, 0.3]

    [stack.self_clear]
    type = "mink.CollisionAvoidanceLimit"

A class's options are its constructor's arguments that a TOML value can give (strings,
numbers, arrays of numbers, booleans); ``model`` is the robot's
(:func:`~wmm_qp.control.mink_configuration.mink_model`, with the task's obstacles), and a
collision limit's ``geom_pairs`` are the robot file's ``[collision]`` self pairs and each
of its collision geoms against every obstacle. An argument without a default is required.

A task's target is set once, at build: ``target_configuration`` (default ``q0``) names a
configuration of the robot file whose value of the task is the target (mink's
``set_target_from_configuration``); a ``FrameTask`` may replace that pose's position
(``target_position_world_m``, m, world) and orientation (``target_quaternion_wxyz``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import inspect
import math
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

import numpy as np

from wmm_qp.errors import UnknownChoiceError, WmmError
from wmm_qp.options import option

if TYPE_CHECKING:
    from wmm_qp.control.objectives.mink_task import MinkTask

MINK_PREFIX = "mink."
FRAME_TYPES = ("body", "geom", "site")
_GIVEN_BY_US = ("model", "geom_pairs")
_ARRAY_HINTS = ("ArrayLike", "_Buffer", "SupportsFloat")
_FRAME_TARGET = ("target_position_world_m", "target_quaternion_wxyz")


def mink_names(kind: str) -> list[str]:
    """Every ``mink.<Class>`` of ``kind``: the task (objective) or limit (constraint)
    classes mink exports."""
    return sorted(MINK_PREFIX + name for name in _mink_classes(kind))


@functools.cache
def mink_type(kind: str, name: str) -> type:
    """The element type ``mink.<Class>`` names: a MinkTask or MinkLimit whose ``Options``
    are the class's arguments (and a task's target). UnknownChoiceError listing the mink
    classes of ``kind``; WmmError for a class a task file cannot give the arguments of."""
    from wmm_qp.control.constraints.mink_limit import MinkLimit
    from wmm_qp.control.objectives.mink_task import MinkTask

    classes = _mink_classes(kind)
    cls = classes.get(name.removeprefix(MINK_PREFIX))
    if cls is None:
        what = "mink task" if kind == "objective" else "mink limit"
        raise UnknownChoiceError(what, name, mink_names(kind))
    fields = [_field(name, p) for p in _arguments(cls)]
    if kind == "objective" and hasattr(cls, "set_target_from_configuration"):
        fields += _target_fields(cls)
    namespace = {"validate": _validate, "__doc__": f"The task-file arguments of mink's {name}."}
    options = dataclasses.make_dataclass(f"{cls.__name__}Options", fields, frozen=True,
                                         namespace=namespace)  # fmt: skip
    base, build = (MinkTask, _build_task) if kind == "objective" else (MinkLimit, _build_limit)
    return type(
        f"Mink{cls.__name__}",
        (base,),
        {"mink_class": cls, "Options": options, "from_params": classmethod(build),
         "__doc__": f"mink's {name} as a stack element ({base.__name__})."},
    )  # fmt: skip


def _mink_classes(kind: str) -> dict[str, type]:
    import mink
    from mink.tasks import BaseTask

    base = BaseTask if kind == "objective" else mink.Limit
    return {
        n: c
        for n, c in vars(mink).items()
        if isinstance(c, type) and issubclass(c, base) and not inspect.isabstract(c)
    }


def _arguments(cls: type) -> list[inspect.Parameter]:
    params = list(inspect.signature(cls.__init__).parameters.values())[1:]
    return [p for p in params if p.name not in _GIVEN_BY_US]


def _field(type_name: str, p: inspect.Parameter) -> tuple[str, type, Any]:
    """(name, type, field) of one constructor argument; WmmError if TOML cannot give it."""
    required = p.default is inspect.Parameter.empty
    hint, doc = str(p.annotation), f"mink's {p.name}"
    array = any(h in hint for h in _ARRAY_HINTS)
    number = isinstance(p.default, (int, float)) and not isinstance(p.default, bool)
    if p.name.endswith("_type") and "str" in hint:
        f = option("" if required else p.default, doc, choices=FRAME_TYPES)
    elif isinstance(p.default, bool):
        f = option(p.default, doc)
    elif isinstance(p.default, tuple):
        f = option(tuple(float(v) for v in p.default), doc)
    elif (array and required) or number:
        f = option(math.nan if required else float(p.default), doc, or_array=array)
    elif "str" in hint and (required or isinstance(p.default, str)):
        f = option("" if required else p.default, doc)
    elif not required:  # left at mink's default: a value is refused (Options.validate)
        return p.name, str, _marked(option("", doc + ", from Python only"), python_only=True)
    else:
        raise WmmError(
            f"{type_name}: its argument {p.name} ({hint}) cannot be given in a task file;"
            " build the mink object in Python and pass it to MinkTask or MinkLimit"
        )
    return p.name, type(f.default), _marked(f, required=required)


def _marked(f: dataclasses.Field, **flags: bool) -> dataclasses.Field:
    """The field with ``flags`` added to its metadata."""
    return dataclasses.field(default=f.default, metadata={**f.metadata, **flags})


def _target_fields(cls: type) -> list[tuple[str, type, Any]]:
    doc = "the robot file's configuration whose value of the task is its target"
    fields = [("target_configuration", str, option("q0", doc))]
    import mink

    if issubclass(cls, mink.FrameTask):
        fields += [
            (_FRAME_TARGET[0], tuple, option((), "the target's position", unit="m", length=3)),
            (_FRAME_TARGET[1], tuple, option((), "the target's orientation", length=4)),
        ]
    return fields


def _validate(options) -> None:
    """The required arguments given, a unit quaternion (ValueError 'key: reason')."""
    for f in dataclasses.fields(options):
        value = getattr(options, f.name)
        if f.metadata.get("required") and (value == "" or _is_nan(value)):
            raise ValueError(f"{f.name}: required (mink's {f.name})")
        if f.metadata.get("python_only") and value != "":
            raise ValueError(f"{f.name}: cannot be given in a task file (build it in Python)")
    quat = getattr(options, _FRAME_TARGET[1], ())
    if quat and abs(np.linalg.norm(quat) - 1.0) > 1e-6:
        raise ValueError(f"{_FRAME_TARGET[1]}: must be a unit quaternion [w, x, y, z]")


def _is_nan(value: Any) -> bool:
    return isinstance(value, float) and math.isnan(value)


def _mink_arguments(cls, ctx, params: dict) -> tuple[dict, Any]:
    """(the mink constructor's arguments, the model) from a block's options."""
    from wmm_qp.control.mink_configuration import mink_model

    options = cls.Options(**params)
    names = {p.name for p in _arguments(cls.mink_class)}
    kwargs = {
        f.name: np.asarray(v) if isinstance(v, tuple) else v
        for f in dataclasses.fields(options)
        if f.name in names and not f.metadata.get("python_only")
        for v in (getattr(options, f.name),)
    }
    model = mink_model(ctx.robot, ctx.obstacles)
    own = inspect.signature(cls.mink_class.__init__).parameters
    if "model" in own:
        kwargs["model"] = model
    if "geom_pairs" in own:
        kwargs["geom_pairs"] = _geom_pairs(ctx)
    return kwargs, model


def _geom_pairs(ctx) -> list[tuple[list[str], list[str]]]:
    """The robot file's self pairs, and its collision geoms against every obstacle."""
    params = ctx.robot.params
    pairs = [([a], [b]) for a, b in params.self_pairs]
    if ctx.obstacles:
        obstacles = [f"obstacle/{ob.name}" for ob in ctx.obstacles]
        pairs.append((list(params.collision_geoms), obstacles))
    return pairs


@contextlib.contextmanager
def _as_value_errors() -> Iterator[None]:
    """mink's errors (a frame the model has not, a cost of the wrong size) as one-line
    ValueErrors, which the stack's build names the element in."""
    from mink.exceptions import MinkError

    try:
        yield
    except MinkError as exc:
        raise ValueError(" ".join(str(exc).split())) from exc


def _build_task(cls, ctx, weight: float | None = None, **params) -> MinkTask:
    kwargs, model = _mink_arguments(cls, ctx, params)
    options = cls.Options(**params)
    with _as_value_errors():
        task = cls.mink_class(**kwargs)
        if hasattr(task, "set_dt"):  # a task of mink's step in seconds: the control period
            task.set_dt(ctx.dt_s)
        element = cls(ctx.robot, task, dt_s=ctx.dt_s, weight=weight, model=model)
        if hasattr(task, "set_target_from_configuration"):
            q = _configuration(ctx.robot, options.target_configuration)
            task.set_target_from_configuration(element.configuration.at_q(q))
            _frame_target(task, options)
    return element


def _configuration(robot, name: str) -> np.ndarray:
    named = robot.params.configurations
    if name not in named:
        valid = ", ".join(sorted(named))
        raise ValueError(f"target_configuration: {name!r} is not in the robot file; valid: {valid}")
    return named[name].copy()


def _frame_target(task, options) -> None:
    """A FrameTask's target position and orientation, where the block gives them."""
    import mink

    position, quat = (getattr(options, k, ()) for k in _FRAME_TARGET)
    if not (position or quat):
        return
    pose = task.transform_target_to_world
    rotation = mink.SO3(np.asarray(quat)) if quat else pose.rotation()
    translation = np.asarray(position) if position else pose.translation()
    task.set_target(mink.SE3.from_rotation_and_translation(rotation, translation))


def _build_limit(cls, ctx, **params):
    kwargs, model = _mink_arguments(cls, ctx, params)
    with _as_value_errors():
        return cls(ctx.robot, cls.mink_class(**kwargs), model=model)
