"""Joint friction, paper eq. 8 (Coulomb + Stribeck + viscous)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wmm_qp.compiled import B1, F8, M, V, kernel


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
        return self._eval(np.asarray(dq_rad_s, dtype=float), 0.0, False)

    def torque_nm(self, dq_rad_s: np.ndarray, sign_velocity_rad_s: float = 0.0) -> np.ndarray:
        """F(dq) of eq. 8 (Nm), the torque friction opposes motion with.

        ``sign_velocity_rad_s`` > 0 replaces sgn(dq) by tanh(dq / sign_velocity_rad_s): an
        observer fed noisy velocities uses it so that noise around rest does not flip the
        sign of the Coulomb term every tick.
        """
        return self._eval(np.asarray(dq_rad_s, dtype=float), sign_velocity_rad_s, True)

    def _eval(self, dq: np.ndarray, sign_velocity_rad_s: float, signed: bool) -> np.ndarray:
        """The magnitude, or (``signed``) F(dq), in four calls: the elementwise arithmetic
        compiled, exp and tanh numpy's own (so the numbers are numpy's formula's)."""
        t = np.empty((2, dq.size))  # [-(dq / v_s)^2, dq / v_sign or sgn(dq)]
        _friction_args(dq, self.vs_rad_s, sign_velocity_rad_s, signed, t)
        e = t[0]
        np.exp(e, out=e)
        if signed and sign_velocity_rad_s > 0:
            s = t[1]
            np.tanh(s, out=s)
        out = np.empty(dq.size)
        _friction_sum(self.fc_nm, self._dfs, self.fv_nm_s_rad, dq, t, signed, out)
        return out


@kernel((V, V, F8, B1, M))
def _friction_args(dq, vs, sign_velocity, signed, t):  # pragma: no cover - compiled
    """t[0] = -(x * x), x = dq / v_s (exp's argument); signed: t[1] = dq / sign_velocity
    (tanh's argument) if sign_velocity > 0, else sgn(dq)."""
    for i in range(dq.size):
        x = dq[i] / vs[i]
        t[0, i] = -(x * x)
        if signed:
            if sign_velocity > 0:
                t[1, i] = dq[i] / sign_velocity
            else:  # numpy's sign: +0.0 at -0.0 as at +0.0, NaN at NaN
                v = dq[i]
                t[1, i] = 1.0 if v > 0 else (-1.0 if v < 0 else (0.0 if v == 0 else v))
    return t


@kernel((V, V, V, V, M, B1, V))
def _friction_sum(fc, dfs, fv, dq, t, signed, out):  # pragma: no cover - compiled
    """out = f_c + (f_s - f_c) t[0] (t[0] = exp(...)); signed: out * t[1] + f_v dq."""
    for i in range(dq.size):
        m = fc[i] + dfs[i] * t[0, i]
        out[i] = m * t[1, i] + fv[i] * dq[i] if signed else m
