"""The ``[feae]`` table: FEAE's gains and switches (paper Table 1), without the code that
computes it (:mod:`wmm_qp.control.feae`), so that reading a task file loads no kernel."""

from __future__ import annotations

from dataclasses import dataclass

from wmm_qp.options import option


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
    converged_rate_per_s: float = option(
        0.0,
        "FEAE idles (dq_N = 0, no gradient computed) once the commanded motion raises H"
        " by less than this fraction of H per second for converged_hold_s, and resumes when"
        " H falls resume_drop below where it idled; 0 = never idles (the paper's eq. 30)",
        unit="1/s",
        nonnegative=True,
    )
    converged_hold_s: float = option(
        1.0, "how long the slow climb must last before FEAE idles", unit="s", nonnegative=True
    )
    resume_drop: float = option(
        0.01, "relative fall of H below its idling value that wakes FEAE", nonnegative=True
    )
    include_handle_weight: bool = option(
        False, "count the handle's weight in tau_g of eq. 23 (the paper's H at q0 leaves it out)"
    )
    gradient_every: int = option(
        1, "the controllers compute grad H every this many ticks and hold dq_N in between"
        " (H itself every tick); 1 = every tick (the paper's eq. 30)", positive=True,
    )  # fmt: skip
    rise_max_per_s: float = option(
        20.0, "dq_N is scaled down where eq. 30 would raise H faster than this multiple of"
        " w1 H1 + w2 H2 per second (near a pole of H: the stretched arm); 0 = never (the"
        " paper's eq. 30)", unit="1/s", nonnegative=True,
    )  # fmt: skip

    def validate(self) -> None:
        """Cross-field rules (from_table calls it; so does Feae): K_c is 3 positive numbers
        and delta 3 numbers, not all zero (H has no direction otherwise)."""
        if len(self.K_c) != 3 or min(self.K_c) <= 0:
            raise ValueError(f"K_c: must be 3 positive numbers, got {list(self.K_c)}")
        if len(self.delta) != 3 or not max(self.delta) > 0:
            raise ValueError(f"delta: must be 3 numbers, not all zero, got {list(self.delta)}")
