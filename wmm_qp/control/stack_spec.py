"""A stack as data: parsed from a task file's ``[stack]`` table, or the default one made
from the ``[controller]`` options, and built into objects for a robot.

The table reads like a problem description (CartesI/O's ``stack`` and ``constraints``)::

    [stack]
    levels = [["ee_velocity"], ["torque_headroom", "feae"], ["centring"]]
    constraints = ["joint_position", "joint_speed", "wheel_speed", "torque"]

    [stack.feae]
    weight = 3.0            # its share of level 2 (objectives only)

    [stack.centring]
    type = "joint_centring" # the registered type; default: the name itself
    gain = 2.0              # the type's own options

Each name is an objective (in ``levels``) or a constraint (in ``constraints``), once.
Its block ``[stack.<name>]`` is optional and holds ``type``, ``weight`` (objectives) and
the type's options; what a block leaves out takes the type's defaults.

Parsing (:func:`parse_stack`) checks the table's shape and the type names and loads no
element's code; the options are checked against each type's ``Options`` where the stack
is built (:func:`resolve_stack`, which imports the types).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from wmm_qp.control.registry import available, known, lookup
from wmm_qp.errors import TaskFileError, UnknownChoiceError, WmmError
from wmm_qp.options import from_table

if TYPE_CHECKING:
    from wmm_qp.control.stack.context import BuildContext
    from wmm_qp.control.stack.stack import Stack

# [controller] options that configure the default stack's elements: with a declared
# [stack] they belong in its blocks, and [controller] refuses them
STACK_SHORTHANDS = (
    "joint_limit_margin_rad",
    "joint_limit_gain",
    "torque_margin",
    "torque_bound",
    "torque_horizon_s",
    "torque_load_rate",
    "rated_load_n",
    "headroom_task",
    "headroom_margin",
    "headroom_horizon_s",
    "headroom_damping",
    "wqp_headroom_weight",
    "wqp_task_weight",
    "accel_torque_time_s",
    "accel_torque_margin",
    "wheel_accel_bound",
    "speed_scale",
    "collision",
)


@dataclass(frozen=True)
class ElementSpec:
    """One objective or constraint of a stack: its name, type and options."""

    name: str
    type: str
    params: dict[str, Any] = field(default_factory=dict)
    weight: float | None = None  # an objective's; None: its type's ``default_weight``


@dataclass(frozen=True)
class StackSpec:
    """Levels of objectives and the constraints, as data (``declared``: from [stack])."""

    levels: tuple[tuple[ElementSpec, ...], ...]
    constraints: tuple[ElementSpec, ...]
    declared: bool = False

    def as_table(self) -> dict[str, Any]:
        """A JSON/TOML-able description (the run's metadata, the recording)."""

        def one(e: ElementSpec, objective: bool) -> dict[str, Any]:
            d = {"name": e.name, "type": e.type, **e.params}
            return d | ({"weight": _weight(e)} if objective else {})

        return {
            "levels": [[one(e, True) for e in level] for level in self.levels],
            "constraints": [one(e, False) for e in self.constraints],
            "declared": self.declared,
        }


def _weight(e: ElementSpec) -> float:
    """An objective's weight: its own, else its type's default."""
    return lookup("objective", e.type).default_weight if e.weight is None else e.weight


def default_stack(cfg) -> StackSpec:
    """Today's hqp (or wqp) from the [controller] options: level 1 the end-effector
    twist, level 2 the torque headroom damped by FEAE (or FEAE alone), and the joint
    position, speed, wheel speed, torque, acceleration-torque, joint- and wheel-acceleration and
    collision bounds as the options switch them on."""
    headroom = ElementSpec(
        "torque_headroom",
        "torque_headroom",
        {
            "margin": cfg.headroom_margin,
            "horizon_s": cfg.headroom_horizon_s,
            "rated_load_n": cfg.rated_load_n,
        },
    )
    ee, feae = ElementSpec("ee_velocity", "ee_velocity"), ElementSpec("feae", "feae")
    if cfg.kind == "wqp":
        level = [dataclasses.replace(ee, weight=cfg.wqp_task_weight)]
        if cfg.headroom_task:
            level.append(dataclasses.replace(headroom, weight=cfg.wqp_headroom_weight))
        levels = (tuple(level + [feae]),)
    elif not cfg.headroom_task:
        levels = ((ee,), (feae,))
    elif cfg.headroom_damping == 0.0:
        levels = ((ee,), (headroom,), (feae,))
    else:
        levels = ((ee,), (headroom, dataclasses.replace(feae, weight=cfg.headroom_damping)))
    pos = {"margin_rad": cfg.joint_limit_margin_rad, "gain": cfg.joint_limit_gain}
    constraints = [
        ElementSpec("joint_position", "joint_position", pos),
        ElementSpec("joint_speed", "joint_speed", {"scale": cfg.speed_scale}),
        ElementSpec("wheel_speed", "wheel_speed", {"scale": cfg.speed_scale}),
    ]
    if cfg.torque_bound:
        # the bound extrapolates the load at its rate wherever the rate is estimated
        rate = cfg.torque_load_rate or (cfg.headroom_task and cfg.kind != "pinv")
        torque = {"margin": cfg.torque_margin, "horizon_s": cfg.torque_horizon_s, "load_rate": rate}
        constraints.append(ElementSpec("torque", "torque", torque))
        if cfg.load_envelope:
            constraints.append(ElementSpec("load_envelope", "load_envelope"))
    if cfg.accel_torque_time_s > 0:
        accel = {"margin": cfg.accel_torque_margin, "time_constant_s": cfg.accel_torque_time_s}
        constraints.append(ElementSpec("acceleration_torque", "acceleration_torque", accel))
    if cfg.joint_accel_bound:
        constraints.append(ElementSpec("joint_acceleration", "joint_acceleration"))
    if cfg.wheel_accel_bound:
        constraints.append(ElementSpec("wheel_acceleration", "wheel_acceleration"))
    if cfg.collision:
        constraints.append(ElementSpec("collision", "collision"))
    return StackSpec(levels, tuple(constraints))


def _names(value: Any, key: str, path: object) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise TaskFileError(path, key, f"must be an array of names, got {value!r}")
    return list(value)


def _element(kind: str, name: str, block: Any, path: object) -> ElementSpec:
    """One element's block: its type among the available names, its weight, and its
    options as written (checked by :func:`resolve_stack`)."""
    where = f"stack.{name}"
    if block is None:
        block = {}
    if not isinstance(block, dict):
        raise TaskFileError(path, where, "must be a table")
    type_name = block.get("type", name)
    if not isinstance(type_name, str):
        raise TaskFileError(path, f"{where}.type", f"must be a string, got {type_name!r}")
    if not known(kind, type_name):
        reason = str(UnknownChoiceError(f"{kind} type", type_name, available(kind)))
        raise TaskFileError(path, f"{where}.type" if "type" in block else where, reason)
    weight = None
    if "weight" in block and kind == "objective":
        weight = block["weight"]
        number = isinstance(weight, (int, float)) and not isinstance(weight, bool)
        if not (number and 0 < weight < float("inf")):
            reason = f"must be a positive finite number, got {weight!r}"
            raise TaskFileError(path, f"{where}.weight", reason)
        weight = float(weight)
    params = {k: v for k, v in block.items() if k not in ("type", "weight")}
    if kind == "constraint" and "weight" in block:
        params["weight"] = block["weight"]  # refused by resolve_stack as an unknown key
    return ElementSpec(name, type_name, params, weight)


def _resolved(kind: str, e: ElementSpec, path: object) -> ElementSpec:
    """The element with its options checked against its type's ``Options`` (one-line
    TaskFileError naming the key) and converted as the type declares them."""
    where = f"stack.{e.name}"
    try:
        cls = lookup(kind, e.type)
    except WmmError as exc:
        raise TaskFileError(path, where, str(exc)) from exc
    own = {f.name for f in dataclasses.fields(cls.Options)}
    for key in e.params:
        if key not in own:
            extra = ("type", "weight") if kind == "objective" else ("type",)
            valid = ", ".join(sorted(own | set(extra)))
            raise TaskFileError(path, f"{where}.{key}", f"unknown key; valid keys: {valid}")
    params = dataclasses.asdict(from_table(cls.Options, dict(e.params), path=path, prefix=where))
    return dataclasses.replace(e, params={k: params[k] for k in e.params})


def resolve_stack(spec: StackSpec, path: object) -> StackSpec:
    """``spec`` with every element's options checked and converted by its type (imports
    the types: where a run is built, or ``wmm-qp run --check``)."""
    return dataclasses.replace(
        spec,
        levels=tuple(tuple(_resolved("objective", e, path) for e in lv) for lv in spec.levels),
        constraints=tuple(_resolved("constraint", e, path) for e in spec.constraints),
    )


def parse_stack(table: Any, path: object) -> StackSpec:
    """The ``[stack]`` table of a task file, validated; one-line TaskFileError otherwise."""
    if not isinstance(table, dict):
        raise TaskFileError(path, "stack", "must be a table")
    if "levels" not in table:
        raise TaskFileError(path, "stack.levels", "missing (an array of levels, each an array)")
    raw = table["levels"]
    if not isinstance(raw, list) or not raw:
        raise TaskFileError(path, "stack.levels", "must be a non-empty array of levels")
    levels = [_names(lv, f"stack.levels[{k}]", path) for k, lv in enumerate(raw)]
    for k, lv in enumerate(levels):
        if not lv:
            raise TaskFileError(path, f"stack.levels[{k}]", "a level needs an objective")
    constraints = _names(table.get("constraints", []), "stack.constraints", path)
    seen: list[str] = [n for lv in levels for n in lv] + constraints
    for n in seen:
        if seen.count(n) > 1:
            raise TaskFileError(path, f"stack.{n}", "named twice (each name is one element)")
        if n in ("levels", "constraints"):
            raise TaskFileError(path, f"stack.{n}", "is a reserved key, not an element name")
    for key in table:
        if key not in ("levels", "constraints") and key not in seen:
            raise TaskFileError(path, f"stack.{key}", "a block for a name not in levels or"
                                " constraints")  # fmt: skip
    return StackSpec(
        tuple(tuple(_element("objective", n, table.get(n), path) for n in lv) for lv in levels),
        tuple(_element("constraint", n, table.get(n), path) for n in constraints),
        declared=True,
    )


def build_stack(spec: StackSpec, ctx: BuildContext) -> Stack:
    """The stack's objects for the context's robot (a declared stack's options checked
    as :func:`resolve_stack` does)."""
    from wmm_qp.control.stack.stack import Stack

    if spec.declared:
        spec = resolve_stack(spec, "<stack>")

    def make(kind: str, e: ElementSpec):
        cls = lookup(kind, e.type)
        try:
            if kind == "objective":
                obj = cls.from_params(ctx, weight=_weight(e), **e.params)
            else:
                obj = cls.from_params(ctx, **e.params)
        except (TypeError, ValueError) as exc:
            raise WmmError(f"stack element {e.name!r} ({e.type}): {exc}") from exc
        obj.name = e.name
        return obj

    return Stack(
        [[make("objective", e) for e in level] for level in spec.levels],
        [make("constraint", e) for e in spec.constraints],
    )
