"""Force exertion ability enhancement (paper eq. 22-30). Stub: the config only."""

from __future__ import annotations

from dataclasses import dataclass

from wmm_qp.config import option


@dataclass(frozen=True)
class FeaeConfig:
    """Table 1 of the paper."""

    enabled: bool = option(True, "run the FEAE secondary objective")
    k_N: float = option(5.0, "null-space gain of eq. 30", nonnegative=True)
    K_c: tuple = option((1.0, 1.0, 10.0), "stiffness for optimisation (diagonal)", positive=True)
    delta: tuple = option((0.0, 0.0, 1.0), "optimisation direction", nonnegative=True)
    alpha: float = option(10000.0, "gravity effect gain of eq. 28", positive=True)
    w1: float = option(0.9, "weight of H1", nonnegative=True)
    w2: float = option(0.1, "weight of H2", nonnegative=True)
