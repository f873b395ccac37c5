"""The nonlinear disturbance observer of paper sec. 3.2 (eq. 16-19, 21)."""

from __future__ import annotations

import numpy as np

from wmm_qp.compiled import B1, F8, M, V, kernel
from wmm_qp.estimation.base import ForceObserver
from wmm_qp.estimation.lapack import gesv
from wmm_qp.robot import N_ARM, N_BASE
from wmm_qp.robot.model import arm_block, arm_mass


def ndob_poles(M_hat: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Eigenvalues (1/s, ascending) of L = X^-1 M_hat^-1 (eq. 18): the error dynamics
    d(tau_d - tau_d_hat)/dt = -L (tau_d - tau_d_hat) (eq. 17, constant disturbance)."""
    L = np.linalg.solve(X, np.linalg.inv(M_hat))
    return np.sort(np.linalg.eigvals(L).real)


class Ndob(ForceObserver):
    """NDOB (eq. 16, 18, 19):

        dz/dt    = -L z + L (N_hat(q, dq) - tau_m - p),   L = X^-1 M_hat(q)^-1
        tau_d    = z + p,                                  p = X^-1 dq
        N_hat    = C_hat dq + g_hat + F_hat(dq)  (eq. 7, F_hat the observer's eq. 8)

    which gives d tau_d/dt = L (tau_d_true - tau_d) without measuring ddq.

    Discretization: implicit (backward) Euler in z,
    (I + dt L_k) z_k = z_{k-1} + dt L_k w_k, w = N_hat - tau_m - p, solved as
    (M_hat X + dt I) z_k = M_hat X z_{k-1} + dt w_k: no inverse, and every eigenvalue of
    (I + dt L)^-1 lies in (0, 1) for any dt and any L with positive eigenvalues, so the
    observer is stable at every control rate however fast its poles.

    The choice of X (docs/design.md, "Departures"). Measured poles of L (1/s, ``ndob_poles``, our
    Gen3 model with handle):

    - X = 100 I (Table 1): at q0 0.0044 ... 8.1; at q_feae 0.010 ... 7.0. The slowest
      time constant is 100-230 s: the estimate would take minutes to converge.
    - a scalar X with the slowest pole at 20 (X = 0.0218 I at q0) puts the fastest at
      3.7e4 (M's condition number is ~1900): velocity noise goes straight into tau_d.
    - default (x_kind = "inverse_mass"): X = (lambda M_hat(q_s))^-1, q_s the first
      reading's configuration, lambda = pole_1_s = 20: all seven poles are 20.0 at q_s
      (2% settling in 4 / lambda = 0.2 s). Elsewhere L = lambda M_hat(q_s) M_hat(q)^-1
      (real positive eigenvalues, a product of two SPD matrices): X built at q0 and used
      at q_feae gives 6.1 ... 490; built at q_feae and used at q0, 0.82 ... 65. Built at
      q_feae (the force-estimation task), used there: all 20.0. After a large
      reconfiguration X is built again at the present configuration (``x_reseat_tol``):
      with S = R^-1 M_hat(q) R^-T (M_hat(q_s) = R R^T, Cholesky), L's poles are
      lambda / eig(S), within [lambda / (1 + d), lambda / (1 - d)] for d = ||S - I||_F;
      once d passes the tolerance (0.5: poles within 13-40 1/s) X = (lambda M_hat(q))^-1
      and z = tau_d - X^-1 dq, so the estimate goes on without a step. Without it, an arm
      that reconfigured from q0 to carry 80 N kept poles down to about 1 1/s: a released
      lean read 20 N for a second.
      Condition (20), X + X^T >= X^T dM/dt X, is sufficient, not necessary;
      with this X it reads dM/dt <= 2 lambda M_hat(q_s), i.e. ||dM/dt|| <= 2 lambda
      lambda_min(M_hat(q_s)) ~ 0.05 kg m^2/s: met while the arm holds (the force-
      estimation experiment), not guaranteed during fast reconfiguration.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.X: np.ndarray | None = None
        self.X_inv: np.ndarray | None = None
        if self.cfg.x_kind == "scalar":
            self.set_X(self.cfg.x_scalar * np.eye(N_ARM))
        self._z = np.zeros(N_ARM)
        self._tau_d = np.zeros(N_ARM)
        self.reseats = 0  # times X was built again (x_reseat_tol)
        self._R_inv: np.ndarray | None = None  # R^-1, M_hat(q_s) = R R^T (inverse_mass)
        self._no_friction = np.zeros(N_ARM)

    def set_X(self, X: np.ndarray) -> None:
        """Fix the constant gain matrix X (7x7, invertible)."""
        X = np.asarray(X, dtype=float)
        if X.shape != (N_ARM, N_ARM) or not np.all(np.isfinite(X)):
            raise ValueError(f"X must be a finite {N_ARM}x{N_ARM} matrix")
        self.X = X
        self.X_inv = np.linalg.inv(X)

    def _seat(self, M_full: np.ndarray) -> None:
        """X = (pole_1_s M_hat(q))^-1 at the present configuration, and R^-1 (M_hat(q) =
        R R^T), against which the drift is measured."""
        M = arm_mass(M_full)
        self.set_X(np.linalg.inv(self.cfg.pole_1_s * M))
        self._R_inv = np.linalg.inv(np.linalg.cholesky(M))

    def poles(self, q_m: np.ndarray) -> np.ndarray:
        """Poles of L at q_m with the current X (1/s)."""
        M, _ = self._dynamics(np.asarray(q_m, dtype=float), np.zeros(N_ARM))
        return ndob_poles(M, self.X)

    def _reset(self) -> None:
        if self.cfg.x_kind == "inverse_mass":
            self.X = self.X_inv = self._R_inv = None
        self._z[:] = 0.0
        self._tau_d[:] = 0.0

    def _update(self, q_m, dq_m, tau_m, dt, first):
        M_full, nle_full = self._dynamics_full(q_m, dq_m)  # the arm block read in the step
        if self.X is None:
            self._seat(M_full)
        elif self._R_inv is not None and 0.0 < self.cfg.x_reseat_tol < _x_drift(
            M_full, self._R_inv
        ):
            # X built again here; z moved so that tau_d = z + X^-1 dq is unchanged
            self._seat(M_full)
            self._z[:] = self._tau_d - self.X_inv @ dq_m
            self.reseats += 1
        F = self._no_friction if first else self._friction(dq_m)  # not used on the first
        if not _ndob_step(
            M_full, nle_full, dq_m, tau_m, F, self.X, self.X_inv, dt, first, self._z, self._tau_d
        ):
            raise np.linalg.LinAlgError("NDOB: M X + dt I is singular")
        return self._tau_d


@kernel((M, M))
def _x_drift(M_full, R_inv):  # pragma: no cover - compiled
    """||S - I||_F with S = R^-1 M_hat(q) R^-T, M_hat(q_s) = R R^T and M_hat(q) the arm
    block of M_full: L's poles are lambda / eig(S) (S symmetric, similar to
    M_hat(q) M_hat(q_s)^-1), each within [lambda / (1 + d), lambda / (1 - d)] for d < 1."""
    M = np.empty((N_ARM, N_ARM))
    arm_block(M_full, M)
    S = np.dot(np.dot(R_inv, M), R_inv.T)
    s = 0.0
    for i in range(N_ARM):
        S[i, i] -= 1.0
        for j in range(N_ARM):
            s += S[i, j] * S[i, j]
    return np.sqrt(s)


@kernel((M, V, V, V, V, M, M, F8, B1, V, V))
def _ndob_step(
    M_full, nle_full, dq_m, tau_m, F, X, X_inv, dt, first, z, tau_d
):  # pragma: no cover - compiled
    """One NDOB step (the class's discretization), z and tau_d written in place; False
    where M_hat X + dt I is singular (z then unchanged).

        p = X^-1 dq;  first: z = -p (tau_d = 0);  else w = N_hat - tau_m - p,
        (M_hat X + dt I) z = M_hat X z_prev + dt w  (LU, LAPACK gesv);  tau_d = z + p

    M_hat is the arm block of crba's M_full, N_hat = nle_full[N_BASE:] + F."""
    M = np.empty((N_ARM, N_ARM))
    arm_block(M_full, M)
    p = np.dot(X_inv, dq_m)
    if first:
        for i in range(N_ARM):
            z[i] = -p[i]
    else:
        A = np.dot(M, X)
        rhs = np.dot(A, z)
        for i in range(N_ARM):
            rhs[i] += dt * (nle_full[N_BASE + i] + F[i] - tau_m[i] - p[i])
            A[i, i] += dt
        # M X is not symmetric in general: LU (LAPACK gesv, as np.linalg.solve)
        if gesv(np.asfortranarray(A), rhs) != 0:
            return False
        for i in range(N_ARM):
            z[i] = rhs[i]
    for i in range(N_ARM):
        tau_d[i] = z[i] + p[i]
    return True
