"""Force exertion ability enhancement, FEAE (paper eq. 22-30), and the force ellipsoid.

Notation (paper sec. 3.3, Table 1):

- J_m (3x7): world-frame translational Jacobian of the arm at the end effector.
- tau_g (7, Nm): generalized gravity force of the arm (tau = M ddq + C dq + g).
- Static analysis, eq. 23: tau_m = J_m^T f_e + tau_g, where f_e (N) is the force the
  end effector EXERTS on its surroundings. The force the surroundings (the user, a
  payload) apply ON the robot is f_ext = -f_e, so tau_m = tau_g - J_m^T f_ext: the
  controllers' torque bound uses that second form (see wmm_qp.control.constraints.torque).
- G_q = pinv(J_m^T) tau_g (N), so that tau_g = J_m^T G_q on the range of J_m^T.
- W_tau = diag(w_tau), a = K_c delta, dx_g = K_c^-1 G_q (eq. 26, m).
- H1 = [a^T J_m W_tau^2 J_m^T a]^-1 (eq. 27), H2 = dx_g^T dx_g / alpha (eq. 28),
  H = w1 H1 - w2 H2 (eq. 29), dq_N = k_N [0_3; grad_qm H] (eq. 30, rad/s).

The gradient is analytic: the second derivatives of the end-effector position enter as
c^T (dJ_m/dq_k) v, which is the q-derivative of the end-effector velocity c^T J_m v for
a fixed joint velocity v. For the Gen3 (a serial chain of revolute joints) that is a
closed form in the columns of J itself (``Feae._dj_contract_many``); for any other arm,
pinocchio's forward-kinematics derivatives, three calls. dtau_g/dq comes from
pinocchio's gravity derivatives.

By default tau_g is the bare arm's (the handle's weight left out): that reproduces the
paper's value at q0 (ours 0.00981, the paper's 0.978e-2; with the 1.7 kg handle counted
it is 0.00991). ``FeaeConfig.include_handle_weight`` counts it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin
from scipy.linalg import get_lapack_funcs

from wmm_qp.options import option

N_BASE = 3
N_ARM = 7
# [c]x = c @ _EPS reshaped 3x3 (Levi-Civita: [c]x[a, b] = eps[a, r, b] c_r)
_EPS = np.zeros((3, 9))
for _r, _a, _b, _sgn in ((2, 1, 0, 1.0), (1, 0, 2, 1.0), (0, 2, 1, 1.0)):
    _EPS[_r, 3 * _a + _b], _EPS[_r, 3 * _b + _a] = _sgn, -_sgn
_I_MAX = np.maximum.outer(np.arange(N_ARM), np.arange(N_ARM))
_I_MIN = np.minimum.outer(np.arange(N_ARM), np.arange(N_ARM))
_dpotrf, _dpotrs = get_lapack_funcs(("potrf", "potrs"), (np.zeros(1),))


@dataclass(frozen=True)
class FeaeConfig:
    """Table 1 of the paper."""

    enabled: bool = option(True, "run the FEAE secondary objective")
    k_N: float = option(5.0, "null-space gain of eq. 30", nonnegative=True)
    K_c: tuple = option((1.0, 1.0, 10.0), "stiffness for optimisation (diagonal)", positive=True)
    delta: tuple = option((0.0, 0.0, 1.0), "optimisation direction", nonnegative=True)
    alpha: float = option(10000.0, "gravity effect gain of eq. 28", positive=True)
    w1: float = option(0.9, "weight of H1", nonnegative=True)
    w2: float = option(0.1, "weight of H2", nonnegative=True)
    converged_rate_per_s: float = option(
        0.0,
        "FEAE idles (dq_N = 0, no gradient computed) once the commanded motion raises H"
        " by less than this fraction of H per second for converged_hold_s, and resumes when"
        " H falls resume_drop below where it idled; 0 = never idles (the paper's eq. 30)",
        unit="1/s",
        nonnegative=True,
    )
    converged_hold_s: float = option(
        1.0, "how long the slow climb must last before FEAE idles", unit="s", nonnegative=True
    )
    resume_drop: float = option(
        0.01, "relative fall of H below its idling value that wakes FEAE", nonnegative=True
    )
    include_handle_weight: bool = option(
        False, "count the handle's weight in tau_g of eq. 23 (the paper's H at q0 leaves it out)"
    )
    gradient_every: int = option(
        1, "the controllers compute grad H every this many ticks and hold dq_N in between"
        " (H itself every tick); 1 = every tick (the paper's eq. 30)", positive=True,
    )  # fmt: skip


@dataclass
class FeaeValue:
    """FEAE at one configuration: H and its parts, the gradient, and G_q."""

    h: float
    h1: float
    h2: float
    grad_qm: np.ndarray  # dH/dq_m (7, 1/rad)
    g_q_n: np.ndarray  # G_q = pinv(J_m^T) tau_g (3, N, world)
    tau_g_nm: np.ndarray  # tau_g (7, Nm)


def _skew(x: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


def _revolute_serial_arm(model: pin.Model, frame_id: int) -> bool:
    """Whether the last N_ARM joints form a serial chain of 1-dof revolute joints ending
    at the frame's joint, with velocity indices N_BASE.. in chain order (the condition of
    ``Feae._dj_contract_many``'s closed form)."""
    frame_joint = model.frames[frame_id].parentJoint
    arm = list(range(model.njoints - N_ARM, model.njoints))
    if arm[-1] != frame_joint or arm[0] < 1:
        return False
    for k, jid in enumerate(arm):
        joint = model.joints[jid]
        name = joint.shortname()
        revolute = name in ("JointModelRX", "JointModelRY", "JointModelRZ") or name.startswith(
            ("JointModelRevoluteUnaligned", "JointModelRUB")
        )
        if not revolute or joint.nv != 1 or joint.idx_v != N_BASE + k:
            return False
        if k > 0 and model.parents[jid] != arm[k - 1]:
            return False
    return True


def _bare_arm_model(robot) -> pin.Model:
    """A copy of the robot's pinocchio model whose last link carries no handle.

    The MJCF handle body is rigidly fixed to the bracelet, so pinocchio merged its
    inertia into joint_7's; here joint_7 gets the bracelet link's own inertia back,
    read from MuJoCo (same file)."""
    model = pin.Model(robot.pin_model)
    mj = robot.mj_model
    last_joint = robot.params.arm_joints[-1]
    body = mj.body(int(mj.joint(last_joint).bodyid[0]))
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, body.iquat)
    rot = rot.reshape(3, 3)
    inertia = rot @ np.diag(body.inertia) @ rot.T
    # the joint frame is the bracelet body frame (the MJCF joint sits at the body origin)
    jid = model.getJointId(last_joint)
    model.inertias[jid] = pin.Inertia(float(body.mass[0]), np.array(body.ipos), inertia)
    return model


class Feae:
    """H (eq. 29) and its analytic gradient on a robot model.

    Works on its own pinocchio data (and, by default, a bare-arm copy of the model),
    so it never disturbs ``robot.pin_data``.
    """

    def __init__(self, robot, cfg: FeaeConfig | None = None) -> None:
        cfg = cfg or FeaeConfig()
        k_c = np.asarray(cfg.K_c, dtype=float)
        delta = np.asarray(cfg.delta, dtype=float)
        if k_c.shape != (3,) or np.any(k_c <= 0):
            raise ValueError("FeaeConfig.K_c must be 3 positive numbers")
        if delta.shape != (3,) or not np.any(delta > 0):
            raise ValueError("FeaeConfig.delta must be 3 numbers, not all zero")
        self.cfg = cfg
        self.robot = robot
        self.model = robot.pin_model if cfg.include_handle_weight else _bare_arm_model(robot)
        self.data = self.model.createData()
        self.frame_id = robot.ee_frame_id
        self.nv = self.model.nv
        self.a = k_c * delta  # K_c delta
        self.k_c_inv2 = 1.0 / k_c**2
        self.w2_tau = np.asarray(robot.params.w_tau, dtype=float) ** 2
        self.w_tau = np.sqrt(self.w2_tau)
        self.k_c_inv = 1.0 / k_c
        self._v = np.zeros(self.nv)
        self._zero = np.zeros(self.nv)
        self._eps_eye = 1e-12 * np.eye(3)
        self._c_rows = np.zeros((3, 3))  # the three (c, v) pairs of the gradient
        self._v_rows = np.zeros((3, N_ARM))
        self._a_mat = self._chol = None
        self._closed_form = _revolute_serial_arm(self.model, self.frame_id)

    # c^T (dJ_m/dq_k) v for all arm joints k, with c (3) and v (7) held fixed: pinocchio's
    # forward-kinematics derivatives (any joint types; the reference the closed form is
    # tested against, tests/test_feae.py)
    def _dj_contract_pinocchio(self, q: np.ndarray, c: np.ndarray, v: np.ndarray) -> np.ndarray:
        self._v[N_BASE:] = v
        pin.computeForwardKinematicsDerivatives(self.model, self.data, q, self._v, self._zero)
        dv_dq_local, _ = pin.getFrameVelocityDerivatives(
            self.model, self.data, self.frame_id, pin.LOCAL
        )
        # world linear velocity = R v_local; d(R v_local)/dq adds -[R v_local]x J_ang
        rot = self.data.oMf[self.frame_id].rotation
        v_world = self._j6[:3, N_BASE:] @ v
        dv = rot @ dv_dq_local[:3, N_BASE:] - _skew(v_world) @ self._j6[3:, N_BASE:]
        return c @ dv

    def _dj_contract_many(self, c: np.ndarray, v: np.ndarray) -> np.ndarray:
        """c_p^T (dJ_m/dq_k) v_p (p pairs x 7) for the rows c (p x 3) and v (p x 7).

        Closed form for a serial chain of revolute joints, from the Jacobian alone: with
        J_i = z_i x (p_e - p_i) (linear column) and z_i (axis, both world), turning joint
        k rotates everything after it, so dJ_i/dq_k = z_k x J_i for k <= i and
        z_i x J_k for k > i. Summed against v:

            c^T (dJ/dq_k) v = c . (z_k x S_k + T_k x J_k),
            S_k = sum_{i >= k} v_i J_i,   T_k = sum_{i < k} v_i z_i.

        Exact (the same second derivatives pinocchio's kinematic derivatives give), at
        the cost of a few 3x7 array operations instead of three derivative passes."""
        jl, z = self._j6[:3, N_BASE:], self._j6[3:, N_BASE:]
        # c . (z_k x S_k) = sum_{i >= k} v_i Q[i, k] and c . (T_k x J_k) = sum_{i < k}
        # v_i Q[k, i] with Q[i, k] = J_i . (c x z_k) = (J^T [c]x Z)[i, k]: both sums are
        # v^T R, R[i, k] = Q[max(i, k), min(i, k)] (Q's lower triangle, mirrored)
        cx = (c @ _EPS).reshape(-1, 3, 3)  # [c_p]x
        q_mat = jl.T @ cx @ z  # (p, 7, 7)
        r_mat = q_mat[:, _I_MAX, _I_MIN]
        return (v[:, None, :] @ r_mat)[:, 0, :]

    def _solve_a(self, rhs: np.ndarray) -> np.ndarray:
        """a_mat^-1 rhs with the Cholesky factor of this evaluation's a_mat."""
        if self._chol is None:
            return np.linalg.solve(self._a_mat, rhs)
        x, _ = _dpotrs(self._chol, rhs)
        return x

    def evaluate(
        self, q: np.ndarray, gradient: bool = True, jacobian: np.ndarray | None = None
    ) -> FeaeValue:
        """H, H1, H2 (eq. 27-29), G_q and (if asked) dH/dq_m at the configuration q (10).

        ``jacobian``: the world-aligned end-effector Jacobian (6x10) at q, if the caller
        has it (the controller's configuration does), so it is not computed twice. The
        bare-arm model differs from the robot's in one inertia only, so its kinematics and
        its Jacobian are the same numbers (tests/test_feae.py). Not used on the pinocchio
        derivative path, which reads this model's own frame placement."""
        q = np.asarray(q, dtype=float)
        m, d, cfg = self.model, self.data, self.cfg
        if jacobian is not None and self._closed_form:
            self._j6 = jacobian
        else:
            self._j6 = pin.computeFrameJacobian(m, d, q, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        jm = self._j6[:3, N_BASE:]
        tau_g = pin.computeGeneralizedGravity(m, d, q)[N_BASE:].copy()
        u = jm.T @ self.a  # J_m^T K_c delta
        s = float(u @ (self.w2_tau * u))
        h1 = 1.0 / max(s, 1e-12)  # s = 0 only where J_m^T K_c delta = 0 (a singularity)
        a_mat = jm @ jm.T
        a_mat += self._eps_eye  # keeps the solve defined at a singularity
        # one Cholesky of the 3x3 SPD a_mat for both solves (LU if it is not numerically SPD)
        self._a_mat = a_mat
        chol, info = _dpotrf(a_mat, lower=0, clean=1)
        self._chol = chol if info == 0 else None
        g_q = self._solve_a(jm @ tau_g)  # pinv(J_m^T) tau_g, J_m full row rank
        dx_g = g_q * self.k_c_inv
        h2 = float(dx_g @ dx_g) / cfg.alpha
        h = cfg.w1 * h1 - cfg.w2 * h2
        if gradient:
            # dH1/dq_k = -H1^2 * 2 a^T dJ_k W^2 J^T a
            # dH2/dq_k = 2/alpha [b^T dJ_k (g - J^T G) + (J^T b)^T dg_k - G^T dJ_k J^T b],
            # b = (J J^T)^-1 K_c^-2 G_q
            b = self._solve_a(self.k_c_inv2 * g_q)
            jtb = jm.T @ b
            dg = pin.computeGeneralizedGravityDerivatives(m, d, q)[N_BASE:, N_BASE:]
            c_rows, v_rows = self._c_rows, self._v_rows
            c_rows[0], c_rows[1], c_rows[2] = self.a, b, g_q
            v_rows[0] = self.w2_tau * u
            v_rows[1] = tau_g - jm.T @ g_q
            v_rows[2] = jtb
            if self._closed_form:
                dj = self._dj_contract_many(c_rows, v_rows)
            else:
                dj = np.array(
                    [
                        self._dj_contract_pinocchio(q, c, v)
                        for c, v in zip(c_rows, v_rows, strict=True)
                    ]
                )
            grad_h1 = -2.0 * h1 * h1 * dj[0]
            grad_h2 = (2.0 / cfg.alpha) * (dj[1] + jtb @ dg - dj[2])
            grad = cfg.w1 * grad_h1 - cfg.w2 * grad_h2
        else:
            grad = np.zeros(N_ARM)
        return FeaeValue(h=h, h1=h1, h2=h2, grad_qm=grad, g_q_n=g_q, tau_g_nm=tau_g)

    def value(self, q: np.ndarray) -> float:
        """H (eq. 29) at q, no gradient."""
        return self.evaluate(q, gradient=False).h

    def null_space_velocity(self, q: np.ndarray) -> np.ndarray:
        """dq_N = k_N [0_3; grad_qm H] (eq. 30, 10 entries, rad/s); zero when disabled."""
        dq_n = np.zeros(self.nv)
        if self.cfg.enabled and self.cfg.k_N > 0:
            dq_n[N_BASE:] = self.cfg.k_N * self.evaluate(q).grad_qm
        return dq_n

    def gravity_torque_norm(self, q: np.ndarray) -> float:
        """||W_tau tau_g|| (Nm), tau_g of this FEAE model (the paper's Fig. 6b at zero load)."""
        tau_g = pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, float))
        x = self.w_tau * tau_g[N_BASE:]
        return math.sqrt(x @ x)  # np.linalg.norm's sqrt(x . x)


class FeaeSchedule:
    """FEAE as a controller uses it tick after tick: when the gradient is computed, and
    when FEAE rests.

    - ``gradient_every`` = N > 1: grad H (and dq_N) is computed on every N-th tick and
      held in between; H itself is evaluated every tick.
    - ``converged_rate_per_s`` > 0: FEAE idles (dq_N = 0, no gradient) once the command
      raises H by less than that fraction of H per second, low-passed over
      ``converged_hold_s`` (its constrained optimum: the arm then stays still instead of
      creeping), and wakes when H falls ``resume_drop`` below where it idled.

    ``evaluate(q, J)`` gives this tick's (FeaeValue, dq_N); ``observe(dq)`` takes the
    command that was sent. Only this object keeps FEAE's memory between ticks."""

    def __init__(self, feae: Feae, dt_s: float) -> None:
        self.feae, self.cfg, self.dt_s = feae, feae.cfg, float(dt_s)
        self.nv = feae.nv
        cfg = self.cfg
        # the gradient only where something reads it: dq_N (k_N > 0) or the convergence test
        self._want = cfg.enabled and (cfg.k_N > 0 or cfg.converged_rate_per_s > 0)
        self.reset()

    def reset(self) -> None:
        """Forget the held gradient and the convergence state."""
        self.idle, self._slow_s, self._h_idle, self._rate_f = False, 0.0, math.nan, 0.0
        self._held: tuple[FeaeValue, np.ndarray] | None = None
        self._age = 0
        self.value: FeaeValue | None = None

    def evaluate(self, q: np.ndarray, J: np.ndarray) -> tuple[FeaeValue, np.ndarray]:
        gradient = self._want and not self.idle
        held = self._held if gradient else None
        if held is not None and self._age + 1 < self.cfg.gradient_every:
            value = self.feae.evaluate(q, gradient=False, jacobian=J)
            value = dataclasses.replace(value, grad_qm=held[0].grad_qm)
            self._age += 1
            dq_n = held[1]
        else:
            value = self.feae.evaluate(q, gradient=gradient, jacobian=J)
            dq_n = np.zeros(self.nv)
            if gradient and self.cfg.k_N > 0:
                dq_n[N_BASE:] = self.cfg.k_N * value.grad_qm
                if not np.isfinite(dq_n).all():  # at a singularity: no FEAE now
                    dq_n[:] = 0.0
            self._held = (value, dq_n) if gradient else None
            self._age = 0
        self.value = value
        return value, dq_n

    def observe(self, dq: np.ndarray) -> None:
        """The command sent this tick: advances the convergence test."""
        cfg, value = self.cfg, self.value
        if cfg.converged_rate_per_s <= 0 or not cfg.enabled or value is None:
            return
        h = value.h
        if self.idle:
            if h < self._h_idle * (1.0 - cfg.resume_drop):
                self.idle, self._slow_s = False, 0.0
            return
        rate = float(value.grad_qm @ dq[N_BASE:]) / max(abs(h), 1e-12)
        # the per-tick rate is noisy (sensor noise moves dq): low-pass it over the hold time
        a = self.dt_s / (cfg.converged_hold_s + self.dt_s)
        self._rate_f = rate if self._slow_s == 0.0 else self._rate_f + a * (rate - self._rate_f)
        self._slow_s += self.dt_s
        if self._slow_s >= cfg.converged_hold_s and self._rate_f < cfg.converged_rate_per_s:
            self.idle, self._h_idle = True, h


@dataclass(frozen=True)
class ForceEllipsoid:
    """The end effector's force manipulability ellipsoid in the world frame.

    The set {f_e : ||diag(1/tau_lim) (J_m^T f_e + tau_g)|| <= 1} (eq. 23-24 with the
    torque limits as the scaling): centre -G_q (the force at which the arm's motors
    carry no load; zero when gravity is left out), principal axes the columns of
    ``axes_world`` (unit vectors), ``radii_n`` the semi-axis lengths in N along them,
    in ascending order.
    """

    center_n: np.ndarray
    radii_n: np.ndarray
    axes_world: np.ndarray


def force_ellipsoid(
    robot,
    q: np.ndarray,
    tau_lim_nm: np.ndarray | None = None,
    include_gravity: bool = True,
) -> ForceEllipsoid:
    """Force manipulability ellipsoid (Yoshikawa) of the end effector at q (10).

    With W = diag(1 / tau_lim) (Nm^-1), f_e^T J_m W^2 J_m^T f_e <= 1 gives radii
    1/sqrt(lambda_i) (N) along the eigenvectors of J_m W^2 J_m^T. ``tau_lim_nm``
    defaults to the robot's (virtual) torque limits. The gravity centre uses the
    robot model's full gravity (handle included: that is what the motors carry).
    """
    q = np.asarray(q, dtype=float)
    lim = np.asarray(robot.params.tau_lim_nm if tau_lim_nm is None else tau_lim_nm, float)
    jm = robot.jacobian(q)[:3, N_BASE:]
    mat = jm @ np.diag(1.0 / lim**2) @ jm.T
    lam, vec = np.linalg.eigh(mat)
    radii = 1.0 / np.sqrt(np.maximum(lam, 1e-300))
    order = np.argsort(radii)
    center = np.zeros(3)
    if include_gravity:
        tau_g = robot.gravity(q[N_BASE:])
        center = -np.linalg.lstsq(jm.T, tau_g, rcond=None)[0]
    return ForceEllipsoid(center_n=center, radii_n=radii[order], axes_world=vec[:, order])
