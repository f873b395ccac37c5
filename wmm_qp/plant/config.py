"""The ``[plant]`` and ``[realism]`` tables of a task file."""

from __future__ import annotations

from dataclasses import dataclass

from wmm_qp.config import option


@dataclass(frozen=True)
class PlantConfig:
    physics_dt_s: float = option(0.001, "MuJoCo time step", unit="s", positive=True)


@dataclass(frozen=True)
class RealismConfig:
    seed: int = option(0, "seed of every random draw of the run", nonnegative=True)
    mass_error: float = option(
        0.05, "relative link-mass error of the controller's model", nonnegative=True
    )
    com_error_m: float = option(
        0.005, "COM offset of the controller's model", unit="m", nonnegative=True
    )
    friction_error: float = option(0.2, "relative friction-parameter error", nonnegative=True)
    tau_noise_nm: float = option(
        0.1, "joint-torque sensor noise (1 sigma)", unit="Nm", nonnegative=True
    )
    dq_noise_rad_s: float = option(
        0.005, "joint-velocity noise (1 sigma)", unit="rad/s", nonnegative=True
    )
