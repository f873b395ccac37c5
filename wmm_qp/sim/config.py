"""The ``[plant]`` and ``[realism]`` tables of a task file.

``[plant]`` describes the simulated robot as it *is*: the physics step, the low-level
joint servo that stands in for the Gen3's own loop, and the joints' true friction (eq. 8).
``[realism]`` describes how far what the controller and the observer *believe* is from
that: model errors, friction-parameter errors, sensor noise and control-rate jitter. Every
realism knob is on by default.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from wmm_qp.options import option

# Joint-servo gains: about 45-50 rad/s closed-loop bandwidth, damping ratio ~0.9, for the
# diagonal of M(q0) = [1.46, 1.83, 0.67, 0.69, 0.025, 0.089, 0.0019] kg m^2 (arm + handle).
# Explicit PD at 1 ms: kd dt / M_ii stays below 0.1 on every joint (well inside stability).
_KP = (3000.0, 3000.0, 1500.0, 1500.0, 60.0, 150.0, 5.0)
_KD = (120.0, 120.0, 60.0, 60.0, 2.5, 6.0, 0.2)
# True joint friction (eq. 8). Not identified on a real Gen3: plausible values for its
# harmonic-drive actuators (large joints about twice the small ones), chosen so friction
# is a visible error source (stiction of 0.8 Nm on joint 2 is ~1.2 N at the handle).
_FC = (0.6, 0.6, 0.6, 0.6, 0.3, 0.3, 0.3)
_FS = (0.8, 0.8, 0.8, 0.8, 0.4, 0.4, 0.4)
_FV = (0.5, 0.5, 0.5, 0.5, 0.2, 0.2, 0.2)
_VS = (0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02)


@dataclass(frozen=True)
class PlantConfig:
    physics_dt_s: float = option(0.001, "MuJoCo time step", unit="s", positive=True)
    servo_kp_nm_rad: tuple = option(
        _KP, "joint-servo position gain (Gen3 low-level loop)", unit="Nm/rad", nonnegative=True
    )
    servo_kd_nm_s_rad: tuple = option(
        _KD, "joint-servo velocity gain", unit="Nm s/rad", nonnegative=True
    )
    servo_ki_nm_rad_s: tuple = option(
        tuple(10.0 * k for k in _KP),
        "joint-servo integral gain (removes the friction's steady error; frozen while saturated)",
        unit="Nm/(rad s)",
        nonnegative=True,
    )
    servo_gravity_ff: bool = option(True, "servo adds the plant's own gravity torque")
    friction_fc_nm: tuple = option(_FC, "true Coulomb friction f_c (eq. 8)", unit="Nm")
    friction_fs_nm: tuple = option(_FS, "true static friction f_s (eq. 8)", unit="Nm")
    friction_fv_nm_s_rad: tuple = option(
        _FV, "true viscous friction f_v (eq. 8)", unit="Nm s/rad", nonnegative=True
    )
    friction_vs_rad_s: tuple = option(
        _VS, "true Stribeck velocity v_s (eq. 8)", unit="rad/s", positive=True
    )
    friction: bool = option(True, "apply joint friction at all")
    # A base of about 50 kg on rubber-rollered mecanum wheels: traction about half its
    # weight (mu 0.5), and the yaw torque of that force at the wheels' lever (0.33 m)
    base_force_max_n: float = option(
        250.0, "the base drive's largest horizontal force (traction)", unit="N", positive=True
    )
    base_torque_max_nm: float = option(
        80.0, "the base drive's largest yaw torque", unit="Nm", positive=True
    )

    def validate(self) -> None:
        """Cross-field rule (from_table calls it; so does the plant): f_s >= f_c >= 0."""
        for i, (c, s) in enumerate(zip(self.friction_fc_nm, self.friction_fs_nm, strict=True)):
            if c < 0:
                raise ValueError(f"friction_fc_nm: entry {i} must not be negative, got {c}")
            if s < c:
                raise ValueError(f"friction_fs_nm: entry {i} must be >= friction_fc_nm ({c})")


@dataclass(frozen=True)
class RealismConfig:
    seed: int = option(0, "seed of every random draw of the run", nonnegative=True)
    mass_error: float = option(
        0.05,
        "relative link-mass error of the controller's model (random sign per link)",
        nonnegative=True,
        hi=0.9,
    )
    com_error_m: float = option(
        0.005, "COM offset of the controller's model (random direction)", unit="m", nonnegative=True
    )
    friction_error: float = option(
        0.2,
        "relative error of the observer's friction parameters (random sign each)",
        nonnegative=True,
        hi=0.9,
    )
    tau_noise_nm: float = option(
        0.1, "joint-torque sensor noise (1 sigma)", unit="Nm", nonnegative=True
    )
    dq_noise_rad_s: float = option(
        0.005, "joint-velocity noise (1 sigma)", unit="rad/s", nonnegative=True
    )
    q_noise_rad: float = option(
        1e-4,
        "joint-position noise (1 sigma; the Gen3's encoders are finer)",
        unit="rad",
        nonnegative=True,
    )
    jitter_s: float = option(
        0.0005,
        "control-tick jitter (1 sigma): each tick's instant moves about its nominal i"
        " control_dt_s, in whole physics steps and at most (k - 1) / 2 of the k steps of a"
        " period either way (the ticks keep their order; zero mean, the clock never"
        " drifts): with 1 ms steps it has no effect at 500 Hz and faster",
        unit="s",
        nonnegative=True,
    )

    def perfect(self) -> RealismConfig:
        """The same seed with every knob off: the model is exact and the sensors clean."""
        return replace(
            self,
            mass_error=0.0,
            com_error_m=0.0,
            friction_error=0.0,
            tau_noise_nm=0.0,
            dq_noise_rad_s=0.0,
            q_noise_rad=0.0,
            jitter_s=0.0,
        )
