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
    x_reseat_tol: float = option(
        0.5,
        "x_kind = inverse_mass: X is built again at the present configuration q (the"
        " estimate kept continuous) once ||R^-1 M_hat(q) R^-T - I||_F exceeds this (M_hat(q_s)"
        " = R R^T where X was built), which keeps every pole within [pole_1_s / (1 + tol),"
        " pole_1_s / (1 - tol)]; 0 = X fixed at the start (the paper's constant X)",
        nonnegative=True,
        hi=0.99,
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
    deadband_filter_s: float = option(
        0.2,
        "time constant of the low-pass of the estimate's size |f| the deadband decides on"
        " (the raw estimate passes); 0 = decide on each tick's estimate",
        unit="s",
        nonnegative=True,
    )
    deadband_hysteresis_n: float = option(
        0.3,
        "an axis that is on stays on until its low-passed estimate is below deadband_n minus this",
        unit="N",
        nonnegative=True,
    )
    tare_s: float = option(
        0.0,
        "zero the estimate at start: after tare_s / 2 (the observer converging), the mean"
        " tau_d over the first tare_s / 2 in which the arm is still (nobody may touch the"
        " handle then) is subtracted from then on (not taken if the arm is not still by"
        " 2 tare_s); removes the static bias of the model error; 0 = off",
        unit="s",
        nonnegative=True,
    )
    tare_still_rad_s: float = option(
        0.002,
        "the tare's stillness: every arm joint's speed, fitted over 0.25 s blocks of the"
        " measured positions, below this",
        unit="rad/s",
        positive=True,
    )
    tare_max_n: float = option(
        3.0,
        "a tare whose force at the handle (its offset through the force map) exceeds this on"
        " an axis is a hand on the handle, not the model's bias: refused, the tare counts"
        " again from the next still block (the default deadband's size: a tare within it"
        " leaves nothing the robot follows once the hand is gone)",
        unit="N",
        positive=True,
    )
    residual_max: float = option(
        0.1,
        "the estimate check: r = tau_d - J_m^T f_e (what no force at the handle explains: a"
        " torque-sensor fault, a contact elsewhere on the arm) above this fraction of"
        " tau_lim on any joint for 0.1 s stops following",
        positive=True,
    )
    force_max_n: float = option(
        150.0,
        "the estimate check: an estimated handle force above this in norm stops following"
        " (above a fall onto the cane: a stumble while walking loads it with up to about 140 N)",
        unit="N",
        positive=True,
    )
    onset_rate_max_n_s: float = option(
        500.0,
        "the estimate check: the estimate changing faster than this (over 0.1 s) stops following",
        unit="N/s",
        positive=True,
    )
    onset_down_rate_max_n_s: float = option(
        1000.0,
        "the estimate check: a downward load on the handle growing or released faster than"
        " this (over 0.1 s) stops following; the rest of the change is held to"
        " onset_rate_max_n_s (a user falling onto the cane loads it downward, at up to about"
        " 700 N/s as the estimate sees it, and one who lets go unloads it as fast)",
        unit="N/s",
        positive=True,
    )
    check_release_s: float = option(
        1.0,
        "after the estimate check tripped, following resumes once the estimate has passed"
        " it and stayed within the deadband for this long",
        unit="s",
        nonnegative=True,
    )
