"""The ``[observer]`` table of a task file."""

from __future__ import annotations

from dataclasses import dataclass

from wmm_qp.config import option

OBSERVERS = ("ndob", "momentum")


@dataclass(frozen=True)
class ObserverConfig:
    kind: str = option("ndob", "force observer", choices=OBSERVERS)
    deadband_n: float = option(
        3.0, "per-axis deadband on the estimate (sec. 4.3)", unit="N", nonnegative=True
    )
