"""The force-observer interface, and what every observer shares: the arm's dynamics
terms from the observer's own model, friction compensation, the tare, the force map, its
residual and the deadband."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from wmm_qp.compiled import M, V, kernel
from wmm_qp.estimation.axis_deadband import Deadband
from wmm_qp.estimation.config import ObserverConfig
from wmm_qp.estimation.lapack import gesv, posv_upper
from wmm_qp.estimation.tare import Tare
from wmm_qp.robot import N_ARM, N_BASE, RobotModel
from wmm_qp.robot.friction import FrictionParams
from wmm_qp.robot.interface import SensorReading
from wmm_qp.robot.model import arm_mass

# Damped force map near a singularity of J_m (stretched arm): below SIGMA_DAMP_M of its
# smallest singular value the fit is damped, lambda^2 = LAMBDA_M^2 (1 - (sigma/SIGMA)^2),
# so noise along the direction the joints cannot sense gives at most 0.05/LAMBDA_M N per
# 0.1 Nm, not 10^4 N (sigma is 0.25 m at q0, 0.29 at q_feae: no damping there).
SIGMA_DAMP_M = 0.1
LAMBDA_M = 0.1


@dataclass(frozen=True)
class ForceEstimate:
    """An observer's output at time ``t_s`` (s).

    tau_d_nm (7): estimated external joint torque, tau_ext = J_m^T F_e (the torque of the
    force ON the robot, sign of eq. 6), tared. f_world_n (3): F_e = pinv(J_m^T) tau_d, the
    force on the robot at the end effector, world frame (N), raw. f_deadbanded_n: the
    deadband's output (sec. 4.3, :class:`~wmm_qp.estimation.axis_deadband.Deadband`).
    residual: max_j |r_j| / tau_lim_j of r = tau_d - J_m^T F_e, the part of the seven
    torques that no force at the handle explains (a sensor fault, a contact elsewhere on
    the arm, model error), per joint as a fraction of what the joint can carry: a wrist
    joint's torques are small, and so is what the model gets wrong there.
    """

    t_s: float
    f_world_n: np.ndarray
    f_deadbanded_n: np.ndarray
    tau_d_nm: np.ndarray
    residual: float = 0.0


class ForceObserver(ABC):
    """Estimates the external force at the handle from q, dq and tau_m only.

    Its model is ``robot_est`` (the controller's, possibly wrong) and its friction model
    ``friction_est``; it never sees the plant's true parameters or force. The arm dynamics
    are of the arm on a base at rest (Assumption 1).

    Why a 3x7 J_m: the user's hand pushes the handle; it transmits no meaningful moment
    and the paper's f_e (eq. 21) is the force part. With a 6x7 Jacobian, pinv(J^T) would
    spread model and friction errors of the wrist joints (short lever arms) into a moment
    estimate and, through the coupling of the least-squares fit, back into the force.
    With 3x7 the 7 torques are fit by a pure force at the handle origin, in least squares:
    F_e = (J_m J_m^T)^-1 J_m tau_d.
    """

    def __init__(
        self,
        cfg: ObserverConfig,
        robot_est: RobotModel,
        dt_s: float,
        friction_est: FrictionParams | None = None,
    ) -> None:
        if not (np.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be positive, got {dt_s!r}")
        self.cfg = cfg
        self.robot = robot_est
        self.dt_s = float(dt_s)
        self.friction = friction_est if cfg.friction_compensation else None
        self._q = np.zeros(N_BASE + N_ARM)
        self._v = np.zeros(N_BASE + N_ARM)
        self._t_last: float | None = None
        self._t_first = 0.0
        self._tau_lim_inv = 1.0 / np.asarray(robot_est.params.tau_lim_nm, dtype=float)
        self.tare = Tare(cfg.tare_s, cfg.tare_still_rad_s)
        self.deadband = Deadband(cfg.deadband_n, cfg.deadband_filter_s, cfg.deadband_hysteresis_n)

    # ---- interface -------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the state; the next reading starts the observer from tau_d = 0."""
        self._t_last = None
        self.tare.reset()
        self.deadband.reset()
        self._reset()

    @property
    def tared(self) -> bool:
        """Whether the tare has been taken."""
        return self.tare.taken

    def update(self, r: SensorReading) -> ForceEstimate:
        """One observer step with the reading of this tick; returns the estimate."""
        dt = self.dt_s
        if self._t_last is not None and r.t_s > self._t_last:
            dt = r.t_s - self._t_last  # the tick's real length (jitter)
        first = self._t_last is None
        if first:
            self._t_first = r.t_s
        self._t_last = r.t_s
        q_m, dq_m = r.q[N_BASE:], r.dq[N_BASE:]
        tau_raw = self._update(q_m, dq_m, np.asarray(r.tau_m_nm, dtype=float), dt, first)
        J = self.robot.jacobian_kept(r.q)  # read here only: no copy
        if self.cfg.tare_s > 0 and not self.tare.taken:
            self.tare.add(r.t_s - self._t_first, q_m, tau_raw)
            if self.tare.taken:
                self._check_tare(J)
        # new arrays: the estimate may keep them
        tau_d, f = np.empty(N_ARM), np.empty(3)
        ratio = _estimate_step(J, tau_raw, self.tare.offset_nm, self._tau_lim_inv, tau_d, f)
        return ForceEstimate(r.t_s, f, self.deadband.apply(f, dt), tau_d, ratio)

    def _check_tare(self, J: np.ndarray) -> None:
        """Refuse a tare whose force at the handle exceeds ``tare_max_n`` on an axis: a
        hand resting on the handle (a model's bias is about 1 N at 5% mass error), which
        the robot would otherwise follow the other way once the hand is gone."""
        f_off = self._fit(J[:3, N_BASE:], self.tare.offset_nm)
        if np.abs(f_off).max() > self.cfg.tare_max_n:
            self.tare.reset()  # not taken: it counts again from the next block

    @abstractmethod
    def _reset(self) -> None: ...

    @abstractmethod
    def _update(
        self, q_m: np.ndarray, dq_m: np.ndarray, tau_m: np.ndarray, dt: float, first: bool
    ) -> np.ndarray:
        """Advance the state; return tau_d (7, Nm)."""

    # ---- shared pieces ---------------------------------------------------------------
    def _dynamics_full(self, q_m: np.ndarray, dq_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """pinocchio's crba (10x10, its upper triangle) and nonLinearEffects (10) of the
        observer's model with the base at rest at zero: views into its data, valid until
        the next call."""
        self._q[N_BASE:] = q_m
        self._v[N_BASE:] = dq_m
        m, d = self.robot.pin_model, self.robot.pin_data
        return pin.crba(m, d, self._q), pin.nonLinearEffects(m, d, self._q, self._v)

    def _dynamics(self, q_m: np.ndarray, dq_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """M_hat(q_m) (7x7) and C_hat dq + g_hat (7) of the observer's model."""
        M_full, nle_full = self._dynamics_full(q_m, dq_m)
        return arm_mass(M_full), nle_full[N_BASE:].copy()

    def _friction(self, dq_m: np.ndarray) -> np.ndarray:
        """F_hat(dq_m) (7, Nm): eq. 8 with the observer's parameters (dq_m a float array)."""
        if self.friction is None:
            return np.zeros(N_ARM)
        return self.friction.torque_nm(dq_m, self.cfg.friction_sign_velocity_rad_s)

    def force_from_torque(self, q: np.ndarray, tau_d: np.ndarray) -> np.ndarray:
        """F_e = pinv(J_m^T) tau_d (eq. 21 made dimensionally right), J_m the 3x7
        translational world-frame Jacobian of the arm at the end effector (N); near a
        singularity (sigma_min(J_m) < SIGMA_DAMP_M) the damped fit
        F_e = (J_m J_m^T + lambda^2 I)^-1 J_m tau_d, which leaves out what the joints
        cannot sense instead of amplifying noise into it."""
        return self._fit(self.robot.jacobian_kept(q)[:3, N_BASE:], tau_d)

    @staticmethod
    def _fit(J_m: np.ndarray, tau_d: np.ndarray) -> np.ndarray:
        """:meth:`force_from_torque` with the 3x7 J_m given."""
        f = np.empty(3)
        _fit_into(np.ascontiguousarray(J_m, dtype=float), np.asarray(tau_d, dtype=float), f)
        return f


@kernel((M, V, V))
def _fit_into(J_m, tau_d, f):  # pragma: no cover - compiled
    """f (3) = the force map of :meth:`ForceObserver.force_from_torque` for the 3x7 J_m
    (C order): a = J_m J_m^T, b = J_m tau_d, damped near a singularity, solved by
    Cholesky (LAPACK posv); where that fails, by LU (gesv; raises if exactly singular)."""
    a = np.dot(J_m, J_m.T)
    b = np.dot(J_m, tau_d)
    # lambda_min(a) >= 4 det(a) / trace(a)^2 (3x3 SPD): the eigenvalues only near it
    a00, a01, a02, a11, a12, a22 = a[0, 0], a[0, 1], a[0, 2], a[1, 1], a[1, 2], a[2, 2]
    tr = a00 + a11 + a22
    det = (
        a00 * (a11 * a22 - a12 * a12)
        - a01 * (a01 * a22 - a12 * a02)
        + a02 * (a01 * a12 - a11 * a02)
    )
    if 4.0 * det < SIGMA_DAMP_M**2 * tr * tr:
        s2 = max(np.linalg.eigvalsh(a)[0], 0.0)
        if s2 < SIGMA_DAMP_M**2:
            lam2 = LAMBDA_M**2 * (1.0 - s2 / SIGMA_DAMP_M**2)
            for i in range(3):
                a[i, i] += lam2
    # J_m J_m^T is 3x3 SPD away from singularities: one Cholesky solve; where the
    # factorisation fails, LU decides (and an exactly singular a raises)
    f[:] = b
    if posv_upper(np.asfortranarray(a), f) != 0:
        f[:] = b
        if gesv(np.asfortranarray(a), f) != 0:
            raise np.linalg.LinAlgError("Singular matrix")


@kernel((M, V, V, V, V, V))
def _estimate_step(J, tau_raw, offset, tau_lim_inv, tau_d, f):  # pragma: no cover - compiled
    """One estimate from the observer's raw tau_d: tau_d = tau_raw - offset (the tare),
    f = the force map of tau_d with J_m = J[:3, N_BASE:] (J the 6x10 Jacobian), written
    into ``tau_d`` and ``f``; returns the residual ratio max_j |r_j| / tau_lim_j of
    r = tau_d - J_m^T f (NaN if any r_j is)."""
    for i in range(tau_d.size):
        tau_d[i] = tau_raw[i] - offset[i]
    J_m = np.ascontiguousarray(J[:3, N_BASE:])
    _fit_into(J_m, tau_d, f)
    jf = np.dot(J_m.T, f)
    ratio = 0.0
    for i in range(tau_d.size):
        v = abs(tau_d[i] - jf[i]) * tau_lim_inv[i]
        if np.isnan(v):
            return v
        ratio = max(ratio, v)
    return ratio
