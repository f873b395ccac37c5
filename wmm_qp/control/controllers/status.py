"""What a controller returns each tick, and the documented status values.

Statuses (``ControlOutput.status``), by precedence:

- ``fallback``: the QP failed (or the input was not finite); the safe command was sent:
  the recovery level's solution if one was computed this tick, else the braking command
  (``Bounds.braking_command``): zero velocity where the bounds allow it, else the previous
  command slowed down as fast as the acceleration bounds (arm torque, wheels) allow.
  Finite and inside every bound. For a non-finite input: zero velocity.
- ``primary_stuck``: the bounds won: ||J dq - dx_r|| > stuck_tol.
- ``recovering``: a torque bound was already violated at q; the command moves back
  toward the allowed set as fast as the other bounds allow.
- ``secondary_failed``: level 2 (FEAE) failed; level 1's solution was sent.
- ``bounds_violated``: (``pinv`` only) eq. 2's command breaks a bound; pinv sends it
  unchanged, as the paper does.
- ``ok``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

OK = "ok"
PRIMARY_STUCK = "primary_stuck"
RECOVERING = "recovering"
SECONDARY_FAILED = "secondary_failed"
FALLBACK = "fallback"
BOUNDS_VIOLATED = "bounds_violated"
STATUSES = (OK, PRIMARY_STUCK, RECOVERING, SECONDARY_FAILED, FALLBACK, BOUNDS_VIOLATED)


@dataclass
class ControlOutput:
    """One tick's command and diagnostics.

    u: (11) wheel-space command [w_fl, w_fr, w_bl, w_br (rad/s), dq_1..dq_7 (rad/s)].
    dq: (10) the generalized velocity it realises [dx_b, dy_b (m/s), dtheta_b, dq_m].
    active_bounds: names of the bounds active at the solution (for pinv: violated).
    feae_h: H (eq. 29) at q. tau_w_norm: ||W_tau tau_s(q)|| (Nm), tau_s = g - J_m^T f_ext.
    primary_residual: ||J dq - dx_r||.
    """

    u: np.ndarray
    dq: np.ndarray
    status: str = OK
    active_bounds: tuple[str, ...] = ()
    solve_time_s: float = 0.0
    feae_h: float = float("nan")
    tau_w_norm: float = float("nan")
    qp_failed: bool = False
    primary_residual: float = 0.0
    tau_s_nm: np.ndarray = field(default_factory=lambda: np.zeros(7))
