"""Joint friction, paper eq. 8 (Coulomb + Stribeck + viscous)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FrictionParams:
    """Per-joint parameters of eq. 8 (arrays of 7):

    F(dq) = [f_c + (f_s - f_c) exp(-|dq / v_s|^2)] sgn(dq) + f_v dq     (Nm)

    f_c Coulomb (Nm), f_s static (Nm), f_v viscous (Nm s/rad), v_s Stribeck velocity (rad/s).
    """

    fc_nm: np.ndarray
    fs_nm: np.ndarray
    fv_nm_s_rad: np.ndarray
    vs_rad_s: np.ndarray

    def __post_init__(self) -> None:
        n = None
        for name in ("fc_nm", "fs_nm", "fv_nm_s_rad", "vs_rad_s"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.ndim != 1 or (n is not None and arr.size != n):
                raise ValueError(f"{name}: must be a vector like the others, got shape {arr.shape}")
            if not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ValueError(f"{name}: must be finite and non-negative")
            n = arr.size
            object.__setattr__(self, name, arr)
        if np.any(self.vs_rad_s <= 0):
            raise ValueError("vs_rad_s: must be positive")
        object.__setattr__(self, "_dfs", self.fs_nm - self.fc_nm)  # kept: used every step

    @classmethod
    def from_config(cls, cfg) -> FrictionParams:
        """The true parameters of a :class:`~wmm_qp.sim.config.PlantConfig`."""
        return cls(
            np.array(cfg.friction_fc_nm),
            np.array(cfg.friction_fs_nm),
            np.array(cfg.friction_fv_nm_s_rad),
            np.array(cfg.friction_vs_rad_s),
        )

    @classmethod
    def zero(cls, n: int = 7) -> FrictionParams:
        return cls(np.zeros(n), np.zeros(n), np.zeros(n), np.ones(n))

    def scaled(self, factors: np.ndarray) -> FrictionParams:
        """Each parameter times its factor; ``factors`` is (4, n): rows fc, fs, fv, vs."""
        f = np.asarray(factors, dtype=float)
        return FrictionParams(
            self.fc_nm * f[0], self.fs_nm * f[1], self.fv_nm_s_rad * f[2], self.vs_rad_s * f[3]
        )

    def magnitude_nm(self, dq_rad_s: np.ndarray) -> np.ndarray:
        """The dry part's magnitude f_c + (f_s - f_c) exp(-|dq / v_s|^2) (Nm)."""
        x = dq_rad_s / self.vs_rad_s
        return self.fc_nm + self._dfs * np.exp(-(x * x))

    def torque_nm(self, dq_rad_s: np.ndarray, sign_velocity_rad_s: float = 0.0) -> np.ndarray:
        """F(dq) of eq. 8 (Nm), the torque friction opposes motion with.

        ``sign_velocity_rad_s`` > 0 replaces sgn(dq) by tanh(dq / sign_velocity_rad_s): an
        observer fed noisy velocities uses it so that noise around rest does not flip the
        sign of the Coulomb term every tick.
        """
        dq = np.asarray(dq_rad_s, dtype=float)
        sgn = np.tanh(dq / sign_velocity_rad_s) if sign_velocity_rad_s > 0 else np.sign(dq)
        return self.magnitude_nm(dq) * sgn + self.fv_nm_s_rad * dq
