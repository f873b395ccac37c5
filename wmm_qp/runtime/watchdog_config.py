"""The ``[watchdog]`` table: when the handle watchdog trips and releases
(:mod:`wmm_qp.runtime.handle_watchdog` runs it)."""

from __future__ import annotations

from dataclasses import dataclass

from wmm_qp.options import option


@dataclass(frozen=True)
class WatchdogConfig:
    """The ``[watchdog]`` table."""

    enabled: bool = option(
        True,
        "brake and hold when the handle sinks below the admittance's prediction"
        " (runtime/handle_watchdog.py; the QP controllers: pinv, the paper's eq. 2 as"
        " published, is measured and never held, so that its fall is the baseline's)",
    )
    sink_tolerance_m: float = option(
        0.02,
        "the sink below the admittance's prediction that trips it (shipped tasks: at most"
        " 4 mm; a handle that cannot carry its load: 0.1-0.4 m)",
        unit="m",
        positive=True,
    )
    release_s: float = option(
        1.0,
        "after a trip, the robot is free again once the force the admittance gets (the"
        " deadband's output) has stayed below release_n on every axis this long (the user"
        " let go)",
        unit="s",
        nonnegative=True,
    )
    release_n: float = option(
        3.0,
        "that force: below it nobody leans (the default deadband's size: with the deadband"
        " on, its output is 0 off and above it on)",
        unit="N",
        positive=True,
    )
