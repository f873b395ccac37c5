"""Typed, validated configuration sections for task files.

Each task-file table (``[controller]``, ``[feae]``, ``[observer]``, ...) is a frozen
dataclass owned by the module it configures. Its fields carry defaults and, in their
metadata, the checks; :func:`from_table` builds one from a TOML table and refuses an
unknown key, a wrong type, a non-finite number, a negative value where one is not
allowed, or a name outside the valid choices, with a one-line :class:`TaskFileError`
naming the file and the dotted key.

Types are inferred from the default: ``float`` (ints accepted), ``int``, ``bool``,
``str``, or ``tuple`` of floats (a TOML array; its length must match the default's
unless ``length=None`` is given); a ``float`` with ``or_array=True`` also takes an array.

Every number is also held to the physical range of its unit (:data:`PHYSICAL_RANGES`,
the largest magnitude a robot of this kind, its user or its simulation can mean; a
field's own ``lo`` / ``hi`` replace it): a value past it is a typo or an attack, and
one that passed would overflow a later computation or run for ever instead of failing
here with the key's name.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, TypeVar

from wmm_qp.errors import TaskFileError

T = TypeVar("T")
_SAME = object()

# unit: the largest magnitude a value in it may take (tasks/README.md, "Ranges")
PHYSICAL_RANGES: dict[str, float] = {
    "N": 1e4,  # forces: 20 times a person's weight on the handle
    "N/s": 1e6,
    "Nm": 1e3,  # torques: 25 times the arm's largest joint-torque limit
    "s": 86400.0,  # times and durations: a day
    "1/s": 1e4,  # rates, gains, poles
    "Hz": 1e3,
    "deg": 3600.0,
    "m": 1e3,  # lengths and positions: a kilometre
    "m/s": 10.0,
    "rad": 100.0,
    "rad/s": 100.0,
    "rad/s^2": 1e4,
    "N/m": 1e7,
    "N s/m": 1e7,
    "N s^2/m": 1e7,
    "Nm/rad": 1e7,
    "Nm s/rad": 1e7,
    "Nm/(rad s)": 1e8,
    "Nm^2 s^2/rad^2": 1e8,
    "s/(kg m^2)": 1e8,
}
UNITLESS_MAX = 1e12  # weights, ratios, counts, seeds


def option(
    default: Any,
    doc: str,
    *,
    unit: str = "",
    positive: bool = False,
    nonnegative: bool = False,
    choices: tuple[str, ...] | None = None,
    length: Any = _SAME,
    lo: float | None = None,
    hi: float | None = None,
    or_array: bool = False,
) -> Any:
    """A dataclass field with a documented default and its validation rules (``or_array``:
    a number, or an array of numbers of any length)."""
    meta = {
        "doc": doc,
        "unit": unit,
        "positive": positive,
        "nonnegative": nonnegative,
        "choices": choices,
        "length": (len(default) if isinstance(default, tuple) else None)
        if length is _SAME
        else length,
        "lo": lo,
        "hi": hi,
        "or_array": or_array,
    }
    if isinstance(default, tuple):
        return dataclasses.field(default=default, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _check_number(value: float, meta: dict, fail) -> None:
    if not math.isfinite(value):
        fail(f"must be finite, got {value!r}")
    if meta.get("positive") and value <= 0:
        fail(f"must be positive, got {value!r}")
    if meta.get("nonnegative") and value < 0:
        fail(f"must not be negative, got {value!r}")
    if meta.get("lo") is not None and value < meta["lo"]:
        fail(f"must be >= {meta['lo']}, got {value!r}")
    if meta.get("hi") is not None and value > meta["hi"]:
        fail(f"must be <= {meta['hi']}, got {value!r}")
    unit = meta.get("unit") or ""
    bound = PHYSICAL_RANGES.get(unit, UNITLESS_MAX)
    if abs(value) > bound and (meta.get("hi") is None or meta.get("lo") is None):
        what = f"an option in {unit}" if unit else "a number without a unit"
        fail(f"must be within +-{bound:g} (the physical range of {what}; tasks/README.md,"
             f" Ranges), got {value!r}")  # fmt: skip


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _float(value: int | float, fail) -> float:
    """``value`` as a float; an integer beyond a float's range (TOML's are unbounded)
    fails instead of raising OverflowError."""
    try:
        return float(value)
    except OverflowError:
        fail(f"must be within +-{UNITLESS_MAX:g}, got an integer of {len(str(value))} digits")
        raise  # fail raises; kept for type checkers


def coerce(value: Any, default: Any, meta: dict, fail) -> Any:
    """Check one value against the type of its default and the field's rules."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            fail(f"must be true or false, got {value!r}")
        return value
    if isinstance(default, int) and not isinstance(default, bool):
        if not isinstance(value, int) or isinstance(value, bool):
            fail(f"must be an integer, got {value!r}")
        _check_number(_float(value, fail), meta, fail)
        return int(value)
    if isinstance(default, float):
        if meta.get("or_array") and isinstance(value, (list, tuple)):
            return coerce(list(value), (), {**meta, "length": None}, fail)
        if not _is_number(value):
            fail(f"must be a number, got {value!r}")
        _check_number(_float(value, fail), meta, fail)
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            fail(f"must be a string, got {value!r}")
        choices = meta.get("choices")
        if choices and value not in choices:
            fail(f"must be one of {', '.join(choices)}, got {value!r}")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, list) or not all(_is_number(v) for v in value):
            fail(f"must be an array of numbers, got {value!r}")
        n = meta.get("length")
        if n is not None and len(value) != n:
            fail(f"must have {n} entries, has {len(value)}")
        for v in value:
            _check_number(_float(v, fail), meta, fail)
        return tuple(float(v) for v in value)
    raise TypeError(f"unsupported option default {default!r}")  # a bug in a config class


def from_table(cls: type[T], table: Any, *, path: object, prefix: str) -> T:
    """Build the config dataclass ``cls`` from a TOML table (or None for all defaults)."""
    if table is None:
        table = {}
    if not isinstance(table, dict):
        raise TaskFileError(path, prefix, "must be a table")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in table:
        if key not in fields:
            raise TaskFileError(
                path, f"{prefix}.{key}", f"unknown key; valid keys: {', '.join(sorted(fields))}"
            )
    kwargs = {}
    for name, f in fields.items():
        if name not in table:
            continue
        key = f"{prefix}.{name}"

        def fail(reason: str, key: str = key) -> None:
            raise TaskFileError(path, key, reason)

        kwargs[name] = coerce(table[name], f.default, dict(f.metadata), fail)
    try:
        obj = cls(**kwargs)
        check = getattr(obj, "validate", None)
        if check is not None:  # cross-field rules: raise ValueError("key: reason")
            check()
    except ValueError as exc:
        k, _, reason = str(exc).partition(": ")
        raise TaskFileError(path, f"{prefix}.{k}" if reason else prefix, reason or k) from exc
    return obj


class CheckedOptions:
    """A mixin for an element's ``Options`` dataclass: every field is checked against its
    rules when the options are made (from Python as from a task file), and then the
    cross-field rules of its ``validate`` if it has one; a ValueError "field: reason"
    otherwise."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]

            def fail(reason: str, name: str = f.name) -> None:
                raise ValueError(f"{name}: {reason}")

            value = getattr(self, f.name)
            value = list(value) if isinstance(value, tuple) else value  # as TOML gives it
            coerce(value, f.default, dict(f.metadata), fail)
        check = getattr(self, "validate", None)
        if check is not None:  # cross-field rules
            check()


def describe(cls: type) -> list[tuple[str, Any, str, str]]:
    """(key, default, unit, doc) for every option of a config class: for docs and --help."""
    return [
        (f.name, f.default, f.metadata.get("unit", ""), f.metadata.get("doc", ""))
        for f in dataclasses.fields(cls)
    ]
