"""The ``[admittance]`` table: eq. 4-5's M_d, B_d, K_d per axis and the top speed, without
the filter (:mod:`wmm_qp.control.admittance`), so that reading a task file loads no kernel."""

from __future__ import annotations

from dataclasses import dataclass

from wmm_qp.options import option


@dataclass(frozen=True)
class AdmittanceConfig:
    """The ``[admittance]`` table. Defaults: the paper's sec. 4.3 values."""

    enabled: bool = option(True, "feed the force estimate through the admittance filter")
    M_d: tuple = option(
        (100.0, 100.0, 100.0), "desired inertia per axis", unit="N s^2/m", positive=True
    )
    B_d: tuple = option(
        (200.0, 200.0, 550.0), "desired damping per axis", unit="N s/m", positive=True
    )
    K_d: tuple = option(
        (0.0, 0.0, 1500.0), "desired stiffness per axis", unit="N/m", nonnegative=True
    )
    max_speed_m_s: float = option(
        0.3,
        "top horizontal speed of the admittance's velocity (a cane's walking pace; bounds"
        " what a wrong estimate can make the robot do)",
        unit="m/s",
        positive=True,
    )
    user_velocity_m_s: tuple = option(
        (0.0, 0.0, 0.0), "the user's own reference velocity dx_user (eq. 5)", unit="m/s"
    )
