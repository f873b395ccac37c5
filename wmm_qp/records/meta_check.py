"""What a recording's ``/run/meta`` (and ``/run/summary``) must hold before the reader
trusts it: the column widths of this version's run log exactly (the reader allocates
``rows x width`` from them), and the meta fields the metrics read, each of its type and
length. Anything else is a one-line :class:`~wmm_qp.errors.RecordingError`.
"""

from __future__ import annotations

import math
from typing import Any

from wmm_qp.errors import RecordingError
from wmm_qp.records.runlog import COLUMNS

_N_Q = COLUMNS["q"][0]
_N_ARM = COLUMNS["tau_applied_nm"][0]
_N_PARTS = COLUMNS["contact_force_n"][0]


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _numbers(n: int, allow_none: bool = False):
    def ok(v: Any) -> bool:
        return (
            isinstance(v, list)
            and len(v) == n
            and all(_number(x) or (allow_none and x is None) for x in v)
        )

    return ok


def _optional(check):
    return lambda v: v is None or check(v)


def _force_segment(v: Any) -> bool:
    return (
        isinstance(v, dict)
        and all(_number(v.get(k)) for k in ("start_s", "end_s", "ramp_s"))
        and isinstance(v.get("kind"), str)
        and isinstance(v.get("shape", "trapezoid"), str)
        and _numbers(3)(v.get("force_world_n"))
    )


# field -> (rule, what it must be); a field absent from a meta is not checked
_META_RULES = {
    "task": (_optional(lambda v: isinstance(v, str)), "a string"),
    "controller": (_optional(lambda v: isinstance(v, str)), "a string"),
    "solver": (_optional(lambda v: isinstance(v, str)), "a string"),
    "observer": (_optional(lambda v: isinstance(v, (str, bool))), "a string"),
    "control_dt_s": (lambda v: _number(v) and v > 0, "a positive number"),
    "duration_s": (_optional(_number), "a number"),
    "interrupted": (lambda v: isinstance(v, bool), "true or false"),
    "plant_diverged_s": (_optional(_number), "a number or null"),
    "overload_ratio": (_optional(_number), "a number or null"),
    "K_d": (_optional(_numbers(3)), "3 numbers or null"),
    "tau_lim_nm": (_numbers(_N_ARM), f"{_N_ARM} numbers"),
    "w_tau": (_numbers(_N_ARM), f"{_N_ARM} numbers"),
    "q_lower": (_numbers(_N_Q, allow_none=True), f"{_N_Q} numbers or nulls"),
    "q_upper": (_numbers(_N_Q, allow_none=True), f"{_N_Q} numbers or nulls"),
    "forces": (
        lambda v: isinstance(v, list) and all(map(_force_segment, v)),
        "a list of force segments",
    ),  # fmt: skip
    "feae": (_optional(lambda v: isinstance(v, dict)), "a table"),
    "contact_parts": (
        _optional(
            lambda v: (
                isinstance(v, list) and len(v) == _N_PARTS and all(isinstance(s, str) for s in v)
            )
        ),
        f"{_N_PARTS} names",
    ),  # fmt: skip
    "safety_stops": (
        lambda v: (
            isinstance(v, list) and all(isinstance(e, dict) and _number(e.get("t_s")) for e in v)
        ),
        "a list of stops, each with its time t_s",
    ),
}
REQUIRED = ("tau_lim_nm", "q_lower", "q_upper")  # the metrics index these directly


def check_meta(meta: Any, path: object, where: str) -> None:
    """A run meta as the metrics read it (``where``: the document it came from)."""
    if not isinstance(meta, dict):
        raise RecordingError(path, f"{where}: the run's meta is not a table")
    for key in REQUIRED:
        if key not in meta:
            raise RecordingError(path, f"{where}: the run's meta has no {key!r}")
    for key, (rule, what) in _META_RULES.items():
        if key in meta and not rule(meta[key]):
            raise RecordingError(path, f"{where}: meta {key!r} must be {what}")


def check_columns(columns: Any, path: object) -> None:
    """The column widths a recording declares are this run log's, exactly."""
    expected = {name: width for name, (width, _, _) in COLUMNS.items()}
    if columns == expected:
        return
    if not isinstance(columns, dict):
        raise RecordingError(path, "/run/meta: 'columns' is not a table of column widths")
    for name, width in columns.items():
        if expected.get(name) != width:
            want = expected.get(name, "no such column")
            raise RecordingError(
                path, f"/run/meta: column {str(name)[:60]!r} of width {str(width)[:30]},"
                f" this version's run log has {want}"
            )  # fmt: skip
    missing = sorted(set(expected) - set(columns))
    raise RecordingError(path, f"/run/meta: columns missing: {', '.join(missing)}")
