"""The ``[controller]`` table of a task file."""

from __future__ import annotations

from dataclasses import dataclass

from wmm_qp.config import option

CONTROLLERS = ("pinv", "hqp", "wqp")


@dataclass(frozen=True)
class ControllerConfig:
    kind: str = option("hqp", "redundancy resolution", choices=CONTROLLERS)
    solver: str = option("proxsuite", "QP backend (see `wmm-qp solvers`)")
    K_x: float = option(10.0, "closed-loop gain of eq. 3, position", unit="1/s", positive=True)
    K_rot: float = option(10.0, "orientation hold gain", unit="1/s", positive=True)
