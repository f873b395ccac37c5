"""The ``[observer]`` table of a task file."""

from __future__ import annotations

from dataclasses import dataclass

from wmm_qp.options import option

OBSERVERS = ("ndob", "momentum")
X_KINDS = ("inverse_mass", "scalar")


@dataclass(frozen=True)
class ObserverConfig:
    kind: str = option("ndob", "force observer", choices=OBSERVERS)
    deadband_n: float = option(
        3.0, "per-axis deadband on the estimate (sec. 4.3)", unit="N", nonnegative=True
    )
    x_kind: str = option(
        "inverse_mass",
        "NDOB's X (eq. 18): inverse_mass = (pole_1_s M_hat(q_start))^-1, so that"
        " L = X^-1 M_hat^-1 = pole_1_s I at the start; scalar = x_scalar I (Table 1: 100)",
        choices=X_KINDS,
    )
    pole_1_s: float = option(
        20.0,
        "observer bandwidth: NDOB pole at the start configuration (x_kind = inverse_mass),"
        " momentum-observer gain K_O; 20 1/s settles to 2% in 0.2 s",
        unit="1/s",
        positive=True,
    )
    x_scalar: float = option(
        100.0, "X = x_scalar I when x_kind = scalar (Table 1)", unit="s/(kg m^2)", positive=True
    )
    friction_compensation: bool = option(True, "subtract the observer's friction model")
    friction_sign_velocity_rad_s: float = option(
        0.01,
        "velocity scale of tanh() that replaces sgn(dq) in the observer's friction model:"
        " about twice the velocity noise, so noise at rest does not flip the Coulomb term",
        unit="rad/s",
        nonnegative=True,
    )
    tare_s: float = option(
        0.0,
        "zero the estimate at start: the mean tau_d over the second half of the first tare_s"
        " seconds (nobody may touch the handle then) is subtracted from then on; removes the"
        " static bias of the model error at the start configuration; 0 = off",
        unit="s",
        nonnegative=True,
    )
