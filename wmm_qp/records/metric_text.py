"""A run's metrics as text, the same in the terminal and in the viewer's summary: each
value with its unit, ``-`` where a metric does not apply, and what a missing clearance
means (nothing came within the range the clearances are measured in).

A metric's unit is its name's suffix (``_m``, ``_n``, ``_s``, ``_us``, ``_pct``,
``_n_per_m``, ``_ticks``) or, for the names without one, :data:`UNITS`.
"""

from __future__ import annotations

from typing import Any

# the units of the metrics whose names carry none
UNITS = {
    "feae_h_start": "(-)",  # eq. 29: a ratio of torques
    "feae_h_end": "(-)",
    "tau_w_norm_start": "Nm",
    "tau_w_norm_end": "Nm",
    "max_torque_ratio": "x tau_lim",
    "residual_max": "x tau_lim",
    "max_bound_excess": "rad/s, Nm",
    "joint_limit_violations": "ticks",
    "qp_failures": "ticks",
    "nan_commands": "ticks",
    "readings_refused": "ticks",
    "estimates_withheld": "ticks",
    "controller_exceptions": "ticks",
    "observer_exceptions": "ticks",
    "command_bound_violations": "ticks",
    "own_command_bound_violations": "ticks",
    "support_mode_triggers": "times",
    "estimate_check_trips": "times",
}
_SUFFIXES = (("_n_per_m", "N/m"), ("_pct", "%"), ("_us", "us"), ("_ticks", "ticks"),
             ("_m", "m"), ("_n", "N"), ("_s", "s"))  # fmt: skip
# what a missing value means where the run had the quantity: nothing within range (m)
_BEYOND = {"min_clearance_m": ("collision_ticks", 1.0),
           "min_self_clearance_m": ("self_collision_ticks", 0.1)}  # fmt: skip


def unit(key: str) -> str:
    """The unit of metric ``key`` ("" for names: task, controller, solver)."""
    if key in UNITS:
        return UNITS[key]
    for suffix, u in _SUFFIXES:
        if key.endswith(suffix):
            return u
    return ""


def number(value: Any) -> str:
    """A value as the tables print it: 4 significant digits, ``-`` for None."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(number(v) for v in value) + "]"
    return str(value)


def value_text(key: str, metrics: dict[str, Any]) -> str:
    """Metric ``key`` of ``metrics`` with its unit; a clearance that none came within
    range of reads ``> 1 m`` (obstacles) or ``> 0.1 m`` (self), not ``-``."""
    value = metrics.get(key)
    if value is None and key in _BEYOND:
        counted, range_m = _BEYOND[key]
        if metrics.get(counted) is not None:
            return f"> {range_m:g} m (none nearer)"
    text = number(value)
    u = unit(key)
    return f"{text} {u}" if u and value is not None else text


def rows(metrics: dict[str, Any]) -> list[tuple[str, str]]:
    """(name, value with unit) of every metric but the per-segment ones, in order."""
    return [(k, value_text(k, metrics)) for k in metrics if k != "segments"]


def summary_markdown(summary: dict[str, Any] | None, interrupted: bool, columns: int = 3
                     ) -> str:  # fmt: skip
    """The summary as a markdown table of ``columns`` (metric, value) pairs side by side
    (the viewer's summary tab shows it whole)."""
    if not summary:
        return "run not finished" if interrupted else "no summary"
    items = rows(summary)
    per = -(-len(items) // columns)
    head = "| " + " | ".join(["metric", "value"] * columns) + " |"
    lines = [head, "|" + "---|---:|" * columns]
    for r in range(per):
        cells = []
        for c in range(columns):
            i = c * per + r
            cells += list(items[i]) if i < len(items) else ["", ""]
        lines.append("| " + " | ".join(cell.replace("|", "/") for cell in cells) + " |")
    head_line = "**interrupted**\n\n" if interrupted else ""
    return head_line + "\n".join(lines)
