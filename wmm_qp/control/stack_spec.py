"""A stack as data: parsed from a task file's ``[stack]`` table, or the default stack of
the controller's kind, and built into objects for a robot.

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

Without ``levels`` the stack is the default one of the controller's kind
(:func:`default_stack`), and the blocks set its elements' options by the same names
(``[stack.torque] margin = 0.9``), their weights, or take one out (``enabled = false``).
Each option is defined once, in its element's ``Options``; the ``[controller]`` names
that once configured the default stack are refused with the new name (``MOVED``).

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

# the default stack's elements (each named as its type), in their order
DEFAULT_OBJECTIVES = ("ee_velocity", "torque_headroom", "feae")
DEFAULT_CONSTRAINTS = (
    "joint_position", "joint_speed", "wheel_speed", "torque", "load_envelope",
    "acceleration_torque", "joint_acceleration", "wheel_acceleration", "collision",
)  # fmt: skip
# [controller] options of earlier versions: where each is set now
_LEVELS_3 = 'declare levels = [["ee_velocity"], ["torque_headroom"], ["feae"]]'
MOVED = {
    "joint_limit_margin_rad": "[stack.joint_position] margin_rad",
    "joint_limit_gain": "[stack.joint_position] gain",
    "torque_margin": "[stack.torque] margin",
    "torque_bound": "[stack.torque] enabled (and [stack.load_envelope] enabled)",
    "torque_horizon_s": "[stack.torque] horizon_s",
    "torque_load_rate": "[stack.torque] load_rate",
    "rated_load_n": "[stack.torque_headroom] rated_load_n",
    "headroom_task": "[stack.torque_headroom] enabled",
    "headroom_margin": "[stack.torque_headroom] margin",
    "headroom_horizon_s": "[stack.torque_headroom] horizon_s",
    "headroom_damping": f"[stack.feae] weight (0, a level of its own: {_LEVELS_3})",
    "wqp_headroom_weight": "[stack.torque_headroom] weight",
    "wqp_task_weight": "[stack.ee_velocity] weight",
    "accel_torque_time_s": "[stack.acceleration_torque] time_constant_s (0: enabled = false)",
    "accel_torque_margin": "[stack.acceleration_torque] margin",
    "load_envelope": "[stack.load_envelope] enabled",
    "joint_accel_bound": "[stack.joint_acceleration] enabled",
    "wheel_accel_bound": "[stack.wheel_acceleration] enabled",
    "collision": "[stack.collision] enabled",
    "speed_scale": "[stack.joint_speed] scale and [stack.wheel_speed] scale",
    "K_x": "[stack.ee_velocity] K_x",
    "K_rot": "[stack.ee_velocity] K_rot",
    "arm_velocity_weight": "[stack.feae] arm_velocity_weight",
    "base_yaw_weight": "[stack.feae] base_yaw_weight",
}
# the default stack's own settings (the stack's, not its elements' defaults)
HEADROOM_DAMPING = 3.0  # FEAE's weight beside the torque headroom in hqp's second level
WQP_HEADROOM_WEIGHT = 1e2  # the headroom's weight in wqp's level (Nm^-2 s^2 against FEAE's 1)


def refuse_moved(controller: Any, path: object) -> None:
    """A ``[controller]`` table naming an option that moved to the stack: a one-line
    TaskFileError with the new name."""
    if isinstance(controller, dict):
        for key in controller:
            if key in MOVED:
                reason = f"moved to the stack: set {MOVED[key]} (tasks/README.md, [stack])"
                raise TaskFileError(path, f"controller.{key}", reason)


@dataclass(frozen=True)
class ElementSpec:
    """One objective or constraint of a stack: its name, type and options."""

    name: str
    type: str
    params: dict[str, Any] = field(default_factory=dict)
    weight: float | None = None  # an objective's; None: its type's ``default_weight``
    enabled: bool = True  # False: a block that takes a default element out


@dataclass(frozen=True)
class StackSpec:
    """Levels of objectives and the constraints, as data. ``declared`` (default: whether
    there are levels): solved as it is (a [stack] with ``levels``, a spec made in
    Python); an undeclared one is the default stack of a controller's kind with
    ``blocks`` (options, weights, ``enabled``) applied (:func:`stack_for`)."""

    levels: tuple[tuple[ElementSpec, ...], ...]
    constraints: tuple[ElementSpec, ...]
    declared: bool | None = None
    blocks: tuple[ElementSpec, ...] = ()

    def __post_init__(self) -> None:
        if self.declared is None:
            object.__setattr__(self, "declared", bool(self.levels))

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


def default_stack(kind: str, blocks: tuple[ElementSpec, ...] = ()) -> StackSpec:
    """Today's hqp (or wqp) for the controller ``kind``: level 1 the end-effector twist,
    level 2 the torque headroom damped by FEAE (wqp: one level of the three), and the
    joint position, speed, wheel speed, torque, load envelope, acceleration-torque,
    joint- and wheel-acceleration and collision bounds; ``blocks`` set their options and
    weights or take them out. The torque bound extrapolates the load at its rate
    wherever the headroom task estimates it (unless its block says otherwise)."""
    given = {b.name: b for b in blocks}
    on = {n for n in DEFAULT_OBJECTIVES + DEFAULT_CONSTRAINTS if given.get(n, _ON).enabled}
    headroom = "torque_headroom" in on
    weights = {"torque_headroom": WQP_HEADROOM_WEIGHT} if kind == "wqp" else {}
    if kind != "wqp" and headroom:
        weights["feae"] = HEADROOM_DAMPING
    rate = headroom and kind != "pinv"
    params = {"torque": {"load_rate": rate}}

    def element(name: str) -> ElementSpec:
        block = given.get(name, _ON)
        weight = block.weight if block.weight is not None else weights.get(name)
        return ElementSpec(name, name, {**params.get(name, {}), **block.params}, weight)

    objectives = [element(n) for n in DEFAULT_OBJECTIVES if n in on]
    if kind == "wqp" or len(objectives) < 2:
        levels = (tuple(objectives),)
    else:
        levels = ((objectives[0],), tuple(objectives[1:]))
    constraints = tuple(element(n) for n in DEFAULT_CONSTRAINTS if n in on)
    return StackSpec(levels, constraints, declared=False, blocks=tuple(blocks))


_ON = ElementSpec("", "")


def with_blocks(spec: StackSpec | None, given: StackSpec) -> StackSpec:
    """``given`` over ``spec``: a declared one replaces it; blocks for the default stack
    update its blocks, element by element (options merged, weight and enabled replaced)."""
    if given.declared or spec is None or spec.declared:
        return given
    merged = {b.name: b for b in spec.blocks}
    for b in given.blocks:
        old = merged.get(b.name)
        if old is not None:
            weight = b.weight if b.weight is not None else old.weight
            b = dataclasses.replace(b, params={**old.params, **b.params}, weight=weight)
        merged[b.name] = b
    return StackSpec((), (), blocks=tuple(merged.values()))


def stack_for(spec: StackSpec | None, kind: str) -> StackSpec:
    """The stack a controller of ``kind`` solves: a declared one as it is, else the
    default one with the spec's blocks."""
    if spec is not None and spec.declared:
        return spec
    return default_stack(kind, spec.blocks if spec is not None else ())


def _names(value: Any, key: str, path: object) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise TaskFileError(path, key, f"must be an array of names, got {value!r}")
    return list(value)


def _element(kind: str, name: str, block: Any, path: object, default: bool = False) -> ElementSpec:
    """One element's block; ``default``: a block of the default stack (``enabled`` is a
    key, ``type`` is not)."""
    where = f"stack.{name}"
    if block is None:
        block = {}
    if not isinstance(block, dict):
        raise TaskFileError(path, where, "must be a table")
    if default and "type" in block:
        raise TaskFileError(path, f"{where}.type", "the default stack's elements keep their"
                            " types (declare levels and constraints for others)")  # fmt: skip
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
    enabled = True
    if default:
        enabled = block.get("enabled", True)
        if not isinstance(enabled, bool):
            reason = f"must be true or false, got {enabled!r}"
            raise TaskFileError(path, f"{where}.enabled", reason)
    keys = ("type", "weight", "enabled") if default else ("type", "weight")
    params = {k: v for k, v in block.items() if k not in keys}
    if kind == "constraint" and "weight" in block:
        params["weight"] = block["weight"]  # refused by resolve_stack as an unknown key
    return ElementSpec(name, type_name, params, weight, enabled)


def _resolved(kind: str, e: ElementSpec, path: object, default: bool = False) -> ElementSpec:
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
            extra += ("enabled",) if default else ()
            valid = ", ".join(sorted(own | set(extra)))
            raise TaskFileError(path, f"{where}.{key}", f"unknown key; valid keys: {valid}")
    params = dataclasses.asdict(from_table(cls.Options, dict(e.params), path=path, prefix=where))
    return dataclasses.replace(e, params={k: params[k] for k in e.params})


def _kind(name: str) -> str:
    return "objective" if name in DEFAULT_OBJECTIVES else "constraint"


def resolve_stack(spec: StackSpec, path: object) -> StackSpec:
    """``spec`` with every element's options (and every default-stack block's) checked and
    converted by its type (imports the types: where a run is built, or ``wmm-qp run
    --check``)."""
    return dataclasses.replace(
        spec,
        levels=tuple(tuple(_resolved("objective", e, path) for e in lv) for lv in spec.levels),
        constraints=tuple(_resolved("constraint", e, path) for e in spec.constraints),
        blocks=tuple(_resolved(_kind(b.name), b, path, default=True) for b in spec.blocks),
    )


def _default_blocks(table: dict, path: object) -> StackSpec:
    """A ``[stack]`` table without levels: blocks for the default stack's elements."""
    for key in table:
        if key == "constraints":
            reason = "needs levels (without, the stack is the default one: blocks set it)"
            raise TaskFileError(path, "stack.constraints", reason)
        if key not in DEFAULT_OBJECTIVES + DEFAULT_CONSTRAINTS:
            valid = ", ".join(("levels",) + DEFAULT_OBJECTIVES + DEFAULT_CONSTRAINTS)
            raise TaskFileError(path, f"stack.{key}", f"not an element of the default stack;"
                                f" valid keys: {valid}")  # fmt: skip
    blocks = tuple(_element(_kind(n), n, b, path, True) for n, b in table.items())
    return StackSpec((), (), blocks=blocks)


def parse_stack(table: Any, path: object) -> StackSpec:
    """The ``[stack]`` table of a task file, validated; one-line TaskFileError otherwise."""
    if not isinstance(table, dict):
        raise TaskFileError(path, "stack", "must be a table")
    if "levels" not in table:
        return _default_blocks(table, path)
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
    """The stack's objects for the context's robot (its options checked as
    :func:`resolve_stack` does)."""
    from wmm_qp.control.stack.stack import Stack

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
